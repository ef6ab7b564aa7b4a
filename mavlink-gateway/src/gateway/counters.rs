//! What was received, accepted and dropped, and the rate limiter for refusal reports.

use std::time::Duration;

use crate::codec::Rejection;

/// What was received, accepted and dropped, by kind. Reported in STATUSTEXT on request
/// (`mmuav-gateway` prints them at exit) and summed into SYS_STATUS.errors_comm.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Datagrams received.
    pub datagrams: u64,
    /// Frames that passed framing, CRC, signing and decoding.
    pub frames: u64,
    /// Datagrams (or trailing bytes) that were not MAVLink.
    pub garbage: u64,
    /// Truncated frames.
    pub truncated: u64,
    /// Frames with a wrong checksum.
    pub bad_crc: u64,
    /// Frames with a message id outside the common dialect.
    pub unknown_id: u64,
    /// Frames whose payload did not decode.
    pub malformed: u64,
    /// Unsigned frames refused (signing on).
    pub unsigned: u64,
    /// Frames with a wrong signature refused (signing on).
    pub bad_signature: u64,
    /// Replayed signed frames refused.
    pub replayed: u64,
    /// Messages addressed to another system or component, ignored.
    pub other_target: u64,
    /// Commands refused (DENIED, FAILED, UNSUPPORTED).
    pub refused_commands: u64,
    /// Setpoints refused (outside the envelope, unsupported frame or mask).
    pub refused_setpoints: u64,
    /// Parameter writes refused (unknown, out of range, not finite).
    pub refused_params: u64,
    /// Mission transfers and commands refused (MISSION_ACK other than ACCEPTED).
    pub refused_mission: u64,
    /// Valid messages we have no use for.
    pub ignored: u64,
}

impl Counters {
    /// Frames dropped before reaching the protocol logic.
    pub fn dropped(&self) -> u64 {
        self.garbage
            + self.truncated
            + self.bad_crc
            + self.unknown_id
            + self.malformed
            + self.unsigned
            + self.bad_signature
            + self.replayed
    }

    pub(super) fn count(&mut self, r: Rejection) {
        let c = match r {
            Rejection::Garbage => &mut self.garbage,
            Rejection::Truncated => &mut self.truncated,
            Rejection::BadCrc => &mut self.bad_crc,
            Rejection::UnknownId => &mut self.unknown_id,
            Rejection::Malformed => &mut self.malformed,
            Rejection::Unsigned => &mut self.unsigned,
            Rejection::BadSignature => &mut self.bad_signature,
            Rejection::Replayed => &mut self.replayed,
        };
        *c += 1;
    }
}

/// Limits STATUSTEXT for refusals that can come in floods (signing, setpoints) to one a second,
/// carrying the count.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Limiter {
    last: Option<Duration>,
    suppressed: u64,
}

impl Limiter {
    /// `Some(n)` (n = refusals folded into this report) when a report may go now.
    pub(super) fn allow(&mut self, now: Duration) -> Option<u64> {
        match self.last {
            Some(t) if now < t + Duration::from_secs(1) => {
                self.suppressed += 1;
                None
            }
            _ => {
                self.last = Some(now);
                let n = self.suppressed + 1;
                self.suppressed = 0;
                Some(n)
            }
        }
    }
}
