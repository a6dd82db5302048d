//! railmill-cell
