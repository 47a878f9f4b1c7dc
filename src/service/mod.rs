//! The REST service (axum + SQLite): routes, store, workers.
