//! Bus cycle benchmark over pseudo-terminals.

fn main() {}
