//! topoq wire protocol: message types, key expressions and error codes.
