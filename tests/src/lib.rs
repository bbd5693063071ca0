//! End-to-end tests live in `tests/tests/`; this library crate only anchors them.
