//! railmill-sim
