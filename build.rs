//! Build script: re-embed the SQL migrations (`sqlx::migrate!`) whenever migrations/ changes.

fn main() {
    println!("cargo:rerun-if-changed=migrations");
}
