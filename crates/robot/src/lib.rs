//! railmill-robot
