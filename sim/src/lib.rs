//! The docking simulator.
