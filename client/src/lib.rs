//! topoq client library.
