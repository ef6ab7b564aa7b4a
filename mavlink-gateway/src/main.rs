//! `mmuav-gateway`: PX4-SITL-style MAVLink 2 gateway.
fn main() {
    println!("mmuav-gateway {}", env!("CARGO_PKG_VERSION"));
}
