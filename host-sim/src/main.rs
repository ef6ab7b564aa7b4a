//! `mmuav-sim`: command-line front end of the simulator.
fn main() {
    println!("mmuav-sim {}", env!("CARGO_PKG_VERSION"));
}
