//! Host counterpart of the MCU firmware (`benches/mcu`): the same items on the same stored
//! trajectory, through the same code (`benches/mcu/src/workload.rs` is included here).
//!
//! ```text
//! cargo run --release --example mcu_items                # wall time per call (ns), all items
//! cargo run --release --example mcu_items -- --list      # item names
//! cargo run --release --example mcu_items -- --item pt2fasmc_step   # one item, for callgrind
//! bash benches/mcu/host-callgrind.sh                     # instructions per call, every item
//! ```
//!
//! With `--item`, every measured call goes through `mcu_measured` followed by `mcu_mark`, both
//! never inlined. benches/mcu/host-callgrind.sh runs `valgrind --tool=callgrind
//! --dump-before='*mcu_measured*' --dump-before='*mcu_mark*'`, so each dump triggered by
//! `mcu_mark` right after one triggered by `mcu_measured` holds exactly one measured call (plus
//! the two or three instructions of the calls themselves).

use std::hint::black_box;
use std::process::ExitCode;
use std::time::Instant;

#[allow(dead_code)]
#[path = "../benches/mcu/src/estimator_load.rs"]
mod estimator_load;
#[allow(dead_code)]
#[path = "../benches/mcu/src/trajectory.rs"]
mod trajectory;
#[allow(dead_code)]
#[path = "../benches/mcu/src/workload.rs"]
mod workload;

use trajectory::Trajectory;
use workload::{Item, Keep, Probe};

static TRAJECTORY: &[u8] = include_bytes!("../benches/mcu/data/trajectory.bin");

/// Wall time of every call of every item.
#[derive(Debug)]
struct Wall {
    ns: Vec<Vec<u64>>,
}

impl Probe for Wall {
    fn measure<R>(&mut self, item: Item, f: impl FnOnce() -> R) -> R {
        let t = Instant::now();
        let r = black_box(f());
        let e = t.elapsed().as_nanos() as u64;
        self.ns[item.index()].push(e);
        r
    }
}

/// One item, each call through [`mcu_measured`].
#[derive(Debug)]
struct Callgrind {
    item: Item,
    calls: u64,
}

#[inline(never)]
fn mcu_measured<R>(f: impl FnOnce() -> R) -> R {
    black_box(f())
}

/// Called right after each measured call: callgrind dumps its counters on entering it.
#[inline(never)]
fn mcu_mark() {
    black_box(())
}

impl Probe for Callgrind {
    fn measure<R>(&mut self, _item: Item, f: impl FnOnce() -> R) -> R {
        self.calls += 1;
        let r = mcu_measured(f);
        mcu_mark();
        r
    }
    fn wants(&self, item: Item) -> bool {
        item == self.item
    }
    fn note(&mut self, _item: Item, _key: &'static str, _value: u32, _how: Keep) {}
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let traj = match Trajectory::parse(TRAJECTORY) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("mcu_items: benches/mcu/data/trajectory.bin: {e}");
            return ExitCode::FAILURE;
        }
    };
    match args.first().map(String::as_str) {
        Some("--list") => {
            for i in Item::ALL {
                println!("{}", i.name());
            }
            ExitCode::SUCCESS
        }
        Some("--item") => {
            let Some(item) = args.get(1).and_then(|n| Item::from_name(n)) else {
                eprintln!("mcu_items: --item needs one of the names --list prints");
                return ExitCode::FAILURE;
            };
            let mut p = Callgrind { item, calls: 0 };
            workload::run_all(&mut p, &traj, None);
            println!("{{\"item\":\"{}\",\"calls\":{}}}", item.name(), p.calls);
            ExitCode::SUCCESS
        }
        None => {
            let mut p = Wall {
                ns: vec![Vec::new(); Item::COUNT],
            };
            workload::run_all(&mut p, &traj, None);
            for i in Item::ALL {
                let v = &mut p.ns[i.index()];
                if v.is_empty() {
                    continue;
                }
                v.sort_unstable();
                println!(
                    "{{\"item\":\"{}\",\"host_ns\":{{\"min\":{},\"median\":{},\"max\":{}}},\"steps\":{}}}",
                    i.name(), v[0], v[v.len() / 2], v[v.len() - 1], v.len()
                );
            }
            ExitCode::SUCCESS
        }
        Some(other) => {
            eprintln!("mcu_items: unknown argument {other:?} (try --list, --item NAME)");
            ExitCode::FAILURE
        }
    }
}
