//! Flight logs in the telemetry-log (`.tlog`) format MAVProxy and QGroundControl write: every
//! MAVLink frame preceded by its time of sending, microseconds since the Unix epoch, as a
//! big-endian u64. pymavlink (`mavlogdump.py`, MAVExplorer), PlotJuggler and QGroundControl's
//! log replay open it. The gateway logs every frame it sends (`mmuav-gateway sitl --tlog FILE`).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// How often the log is flushed to disk (wall clock), so a killed process loses little.
const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// An open telemetry log.
#[derive(Debug)]
pub struct Tlog {
    out: BufWriter<File>,
    path: String,
    frames: u64,
    last_flush: SystemTime,
    error: Option<String>,
}

/// Microseconds since the Unix epoch now.
pub fn unix_us(t: SystemTime) -> u64 {
    t.duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros().min(u128::from(u64::MAX)) as u64)
}

impl Tlog {
    /// Creates (truncates) `path`.
    pub fn create(path: &Path) -> Result<Self, String> {
        let f = File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Self {
            out: BufWriter::new(f),
            path: path.display().to_string(),
            frames: 0,
            last_flush: SystemTime::now(),
            error: None,
        })
    }

    /// Appends one frame sent now. A write error is kept (reported by [`Tlog::finish`]) and
    /// stops the logging; the vehicle goes on.
    pub fn write(&mut self, frame: &[u8]) {
        if self.error.is_some() {
            return;
        }
        let now = SystemTime::now();
        let r = self
            .out
            .write_all(&unix_us(now).to_be_bytes())
            .and_then(|()| self.out.write_all(frame));
        let r = r.and_then(|()| {
            if now.duration_since(self.last_flush).unwrap_or_default() >= FLUSH_EVERY {
                self.last_flush = now;
                self.out.flush()
            } else {
                Ok(())
            }
        });
        match r {
            Ok(()) => self.frames += 1,
            Err(e) => {
                log::error!("{}: {e}; logging stopped", self.path);
                self.error = Some(format!("{}: {e}", self.path));
            }
        }
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Flushes and closes; the number of frames, or the first write error.
    pub fn finish(mut self) -> Result<u64, String> {
        if let Some(e) = self.error {
            return Err(e);
        }
        self.out
            .flush()
            .map_err(|e| format!("{}: {e}", self.path))?;
        Ok(self.frames)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::Codec;
    use mavlink::dialects::common::*;

    /// Frames written read back in order, each after an 8-byte big-endian timestamp close to
    /// now.
    #[test]
    fn frames_are_timestamped_big_endian() {
        let dir = std::env::temp_dir().join(format!("mmuav-tlog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.tlog");
        let mut codec = Codec::new(1, 1, None);
        let frames: Vec<Vec<u8>> = (0..3)
            .map(|i| {
                codec.encode(&MavMessage::ATTITUDE(ATTITUDE_DATA {
                    time_boot_ms: i,
                    ..Default::default()
                }))
            })
            .collect();
        let before = unix_us(SystemTime::now());
        let mut log = Tlog::create(&path).unwrap();
        for f in &frames {
            log.write(f);
        }
        assert_eq!(log.finish(), Ok(3));
        let bytes = std::fs::read(&path).unwrap();
        let mut at = 0;
        for f in &frames {
            let t = u64::from_be_bytes(bytes[at..at + 8].try_into().unwrap());
            assert!(t >= before && t < before + 10_000_000, "{t} vs {before}");
            assert_eq!(&bytes[at + 8..at + 8 + f.len()], &f[..]);
            at += 8 + f.len();
        }
        assert_eq!(at, bytes.len());
        std::fs::remove_dir_all(&dir).ok();
    }
}
