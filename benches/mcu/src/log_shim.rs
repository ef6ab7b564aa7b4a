//! A `log::Log` that prints the core's records on the semihosting console, one line each:
//! `[LEVEL target] message` (a defmt-like shim over the `log` facade).
use log::{LevelFilter, Log, Metadata, Record};

struct SemihostingLogger;

static LOGGER: SemihostingLogger = SemihostingLogger;

impl Log for SemihostingLogger {
    fn enabled(&self, _m: &Metadata) -> bool {
        true
    }

    fn log(&self, r: &Record) {
        crate::out::print(format_args!("[{} {}] {}\n", r.level(), r.target(), r.args()));
    }

    fn flush(&self) {}
}

/// Installs the logger (Info and above). A second call is ignored.
pub fn init() {
    if log::set_logger(&LOGGER).is_ok() {
        log::set_max_level(LevelFilter::Info);
    }
}
