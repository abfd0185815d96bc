//! Integration tests: the real `turbine` binary on the bundled data, and bad input.

mod bad_input;
mod nodes;
mod study;
