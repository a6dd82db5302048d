//! railmill-process
