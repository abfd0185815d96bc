//! Integration tests: the real binaries — the in-process study, bad input, the node set over
//! DDS, and interop with a DDS nobody here wrote (Cyclone DDS from PyPI).

mod bad_input;
mod bags;
mod containers;
mod discovery;
mod faults;
mod fleets;
mod foxglove;
mod hostile;
mod hosts;
mod house;
mod interop;
mod interrupts;
mod live;
mod nodes;
mod security;
mod soak;
mod study;
