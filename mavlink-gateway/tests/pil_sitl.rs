//! `mmuav-gateway sitl --pil`: the PIL firmware under QEMU flies the SITL vehicle. Needs
//! `qemu-system-arm` and the firmware ELF (`cd benches/mcu && cargo build --release --bins`),
//! so it is `#[ignore]`d in a plain `cargo test`; scripts/test-all.sh runs it with `--ignored`.
//! QEMU is the gateway's child, killed by its pid when the gateway's link to it is dropped.

use std::process::Command;

#[test]
#[ignore = "needs qemu-system-arm and the PIL firmware (cd benches/mcu && cargo build --release --bins); scripts/test-all.sh runs it"]
fn sitl_pil_flies_half_a_second_airborne_with_the_firmware_computing_every_step() {
    let out = Command::new(env!("CARGO_BIN_EXE_mmuav-gateway"))
        .args([
            "sitl",
            "--pil",
            "--airborne",
            "--duration",
            "0.5",
            "--speed",
            "max",
        ])
        // Nobody listens: the frames go to unused local ports.
        .args([
            "--gcs",
            "udpout:127.0.0.1:24550",
            "--offboard",
            "udpout:127.0.0.1:24540",
        ])
        .output()
        .expect("run mmuav-gateway");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("Simulation stopped"), "{err}");
    let line = err
        .lines()
        .find(|l| l.contains("PIL: "))
        .unwrap_or_else(|| panic!("no PIL line: {err}"));
    let steps: u32 = line
        .split("PIL: ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    // 0.5 s at 1 kHz (the gateway's loop may take a few steps more before it stops).
    assert!((500..=520).contains(&steps), "{line}");
    assert!(
        line.contains("frame errors 0, held 0, timeouts 0"),
        "{line}"
    );
    let max: u32 = line
        .split("(max ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    assert!(max > 1_000, "{line}");
}
