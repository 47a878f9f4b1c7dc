//! Build script: re-embed the SQL migrations (`sqlx::migrate!`) whenever migrations/ changes
//! (the SQLite ones in migrations/, the PostgreSQL ones in migrations/postgres/).

fn main() {
    println!("cargo:rerun-if-changed=migrations");
    println!("cargo:rerun-if-changed=migrations/postgres");
}
