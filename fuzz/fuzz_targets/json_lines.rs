//! The JSON-lines readers of `mmuav-sim type-reduce` and `mmuav-sim fis eval` (the per-line
//! functions of host-sim/src/cli_fuzzy.rs, included by path): the first byte picks the reader;
//! for `fis eval` the first line is the system description and every further line a point.
//! No panic; every answer is a JSON value or an error string.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mmuav_core::fuzzy::{DynSortOrder, TypeReducer};

#[allow(dead_code, unreachable_pub)]
#[path = "../../host-sim/src/cli_fuzzy.rs"]
mod cli_fuzzy;

fn check(out: Result<String, String>) {
    if let Ok(s) = out {
        assert!(serde_json::from_str::<serde_json::Value>(&s).is_ok(), "{s}");
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let mut order = DynSortOrder::new();
    let mut lines = rest.split(|&b| b == b'\n');
    if mode % 2 == 0 {
        let method = TypeReducer::ALL[(mode as usize / 2) % 3];
        for line in lines.take(16) {
            check(cli_fuzzy::reduce_line(method, mode & 8 != 0, &mut order, line));
        }
    } else {
        let Some(system) = lines.next() else {
            return;
        };
        let Ok(text) = std::str::from_utf8(system) else {
            return;
        };
        let Ok(fis) = cli_fuzzy::parse_fis(text, None) else {
            return;
        };
        for line in lines.take(16) {
            check(cli_fuzzy::eval_line(&fis, mode & 4 != 0, mode & 8 != 0, &mut order, line));
        }
    }
});
