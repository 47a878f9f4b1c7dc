//! Integration tests: scene_errors.
