//! MAVLink 2 framing of datagrams, through the `mavlink` crate (common dialect): parsing with
//! CRC check, classification of what was dropped, signing of outgoing frames and verification
//! of incoming ones (MAVLink 2 message signing, sha256_48 with a 32-byte key).
//!
//! One datagram may hold several frames. Each datagram is parsed on its own, so a truncated frame
//! can never swallow the start of the next datagram.

use mavlink::dialects::common::MavMessage;
use mavlink::{
    MAVLinkMessageRaw, MAVLinkV2MessageRaw, MavHeader, MavlinkReader, MavlinkVersion, Message,
    SigningConfig, SigningData,
};

/// Why an incoming frame (or datagram) was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// No MAVLink start marker, or bytes left over after the valid frames.
    Garbage,
    /// A frame shorter than its header announces.
    Truncated,
    /// A complete frame whose checksum is wrong.
    BadCrc,
    /// A message id the common dialect does not define.
    UnknownId,
    /// A known message whose payload does not decode (e.g. an enum value out of range).
    Malformed,
    /// Signing is on and the frame is not signed (MAVLink 1 frames are never signed).
    Unsigned,
    /// Signing is on and the signature does not match the key.
    BadSignature,
    /// Signing is on and the signature is valid but its timestamp is not newer than the last one
    /// seen on that stream (a replay).
    Replayed,
}

impl Rejection {
    /// Short lower-case name, used in STATUSTEXT and the counters.
    pub fn name(self) -> &'static str {
        match self {
            Self::Garbage => "garbage",
            Self::Truncated => "truncated",
            Self::BadCrc => "bad CRC",
            Self::UnknownId => "unknown id",
            Self::Malformed => "malformed",
            Self::Unsigned => "unsigned",
            Self::BadSignature => "bad signature",
            Self::Replayed => "replayed",
        }
    }

    /// Whether this rejection is a signing refusal (reported by STATUSTEXT).
    pub fn is_signing(self) -> bool {
        matches!(self, Self::Unsigned | Self::BadSignature | Self::Replayed)
    }
}

/// A frame that passed framing, CRC, signing and decoding.
#[derive(Debug, Clone)]
pub struct Decoded {
    /// Sender's header.
    pub header: MavHeader,
    /// The message.
    pub msg: MavMessage,
}

/// Result of parsing one datagram.
#[derive(Debug, Default)]
pub struct DatagramOutcome {
    /// Accepted frames, in order.
    pub frames: Vec<Decoded>,
    /// What was dropped, with the message id when known.
    pub rejected: Vec<(Rejection, Option<u32>)>,
}

/// Loads a 32-byte signing key: 64 hexadecimal characters (whitespace ignored) or 32 raw bytes.
pub fn parse_signing_key(bytes: &[u8]) -> Result<[u8; 32], String> {
    let text: Option<String> = std::str::from_utf8(bytes)
        .ok()
        .map(|s| s.chars().filter(|c| !c.is_whitespace()).collect());
    if let Some(t) = text.filter(|t| t.len() == 64) {
        let mut key = [0u8; 32];
        for (i, k) in key.iter_mut().enumerate() {
            *k = u8::from_str_radix(&t[2 * i..2 * i + 2], 16).map_err(|_| {
                format!("signing key: `{}` is not hexadecimal", &t[2 * i..2 * i + 2])
            })?;
        }
        return Ok(key);
    }
    if bytes.len() == 32 {
        let mut key = [0u8; 32];
        key.copy_from_slice(bytes);
        return Ok(key);
    }
    Err(format!(
        "signing key: expected 64 hexadecimal characters or 32 raw bytes, got {} bytes",
        bytes.len()
    ))
}

/// Encodes and decodes frames for one MAVLink identity (system id, component id).
#[derive(Debug)]
pub struct Codec {
    system_id: u8,
    component_id: u8,
    sequence: u8,
    signing: Option<Signing>,
}

struct Signing {
    key: [u8; 32],
    data: SigningData,
}

impl core::fmt::Debug for Signing {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("Signing { key: <hidden> }")
    }
}

impl Codec {
    /// A codec sending as `system_id`/`component_id`; with a key, it signs everything it sends
    /// and accepts only signed frames (unsigned HEARTBEATs excepted, so links are discovered).
    pub fn new(system_id: u8, component_id: u8, key: Option<[u8; 32]>) -> Self {
        Self {
            system_id,
            component_id,
            sequence: 0,
            signing: key.map(|key| Signing {
                key,
                data: SigningData::from_config(SigningConfig::new(key, 0, true, false)),
            }),
        }
    }

    /// Whether signing is on.
    pub fn signing(&self) -> bool {
        self.signing.is_some()
    }

    /// Serialises `msg` into one MAVLink 2 frame (signed when a key is set).
    pub fn encode(&mut self, msg: &MavMessage) -> Vec<u8> {
        let header = MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        let mut raw = MAVLinkV2MessageRaw::new();
        match &self.signing {
            Some(s) => {
                raw.serialize_message_for_signing(header, msg);
                s.data.sign_message(&mut raw);
            }
            None => raw.serialize_message(header, msg),
        }
        raw.raw_bytes().to_vec()
    }

    /// Parses every frame of one datagram.
    pub fn decode_datagram(&self, bytes: &[u8]) -> DatagramOutcome {
        let mut out = DatagramOutcome::default();
        let mut reader = MavlinkReader::with_capacity(bytes.len().max(1), bytes);
        let mut consumed = 0usize;
        while let Ok(raw) = reader.read_any_raw_message::<MavMessage>() {
            let (version, id, payload, len) = match &raw {
                MAVLinkMessageRaw::V1(m) => (
                    MavlinkVersion::V1,
                    u32::from(m.message_id()),
                    m.payload(),
                    m.raw_bytes().len(),
                ),
                MAVLinkMessageRaw::V2(m) => (
                    MavlinkVersion::V2,
                    m.message_id(),
                    m.payload(),
                    m.raw_bytes().len(),
                ),
            };
            consumed += len;
            if let Some(rejection) = self.check_signature(&raw, id) {
                out.rejected.push((rejection, Some(id)));
                continue;
            }
            match MavMessage::parse(version, id, payload) {
                Ok(msg) => out.frames.push(Decoded {
                    header: MavHeader {
                        system_id: raw.system_id(),
                        component_id: raw.component_id(),
                        sequence: raw.sequence(),
                    },
                    msg,
                }),
                Err(_) => out.rejected.push((Rejection::Malformed, Some(id))),
            }
        }
        if consumed < bytes.len() {
            if out.frames.is_empty() && out.rejected.is_empty() {
                out.rejected.push(classify(bytes));
            } else {
                out.rejected.push((Rejection::Garbage, None));
            }
        }
        out
    }

    fn check_signature(&self, raw: &MAVLinkMessageRaw, id: u32) -> Option<Rejection> {
        let signing = self.signing.as_ref()?;
        // HEARTBEAT may come unsigned: it carries no command, and lets us learn the peer.
        const HEARTBEAT: u32 = 0;
        match raw {
            MAVLinkMessageRaw::V1(_) if id == HEARTBEAT => None,
            MAVLinkMessageRaw::V1(_) => Some(Rejection::Unsigned),
            MAVLinkMessageRaw::V2(m) => {
                let signed = m.incompatibility_flags() & mavlink::consts::v2::IFLAG_SIGNED != 0;
                if !signed {
                    return (id != HEARTBEAT).then_some(Rejection::Unsigned);
                }
                if signing.data.verify_signature(m) {
                    return None;
                }
                let mut sig = [0u8; 6];
                m.calculate_signature(&signing.key, &mut sig);
                Some(if sig == m.signature_value() {
                    Rejection::Replayed
                } else {
                    Rejection::BadSignature
                })
            }
        }
    }
}

/// Why a datagram without any valid frame was dropped (diagnostics only: the crate did the
/// framing; this looks at the first start marker to name the problem).
fn classify(bytes: &[u8]) -> (Rejection, Option<u32>) {
    let Some(start) = bytes.iter().position(|&b| b == 0xFD || b == 0xFE) else {
        return (Rejection::Garbage, None);
    };
    let f = &bytes[start..];
    let (header_len, id) = if f[0] == 0xFD {
        if f.len() < 10 {
            return (Rejection::Truncated, None);
        }
        let sysid32 = f[2] & mavlink::consts::v2::IFLAG_SYSID32 != 0;
        let (h, at) = if sysid32 { (13, 10) } else { (10, 7) };
        if f.len() < h {
            return (Rejection::Truncated, None);
        }
        (h, u32::from_le_bytes([f[at], f[at + 1], f[at + 2], 0]))
    } else {
        if f.len() < 6 {
            return (Rejection::Truncated, None);
        }
        (6, u32::from(f[5]))
    };
    let signed = f[0] == 0xFD && f[2] & mavlink::consts::v2::IFLAG_SIGNED != 0;
    let frame_len = header_len + usize::from(f[1]) + 2 + if signed { 13 } else { 0 };
    if MavMessage::default_message_from_id(id).is_none() {
        (Rejection::UnknownId, Some(id))
    } else if f.len() < frame_len {
        (Rejection::Truncated, Some(id))
    } else {
        (Rejection::BadCrc, Some(id))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{MavCmd, COMMAND_LONG_DATA, HEARTBEAT_DATA};

    fn arm() -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            param1: 1.0,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        })
    }

    #[test]
    fn round_trip_and_several_frames_per_datagram() {
        let mut gcs = Codec::new(255, 190, None);
        let vehicle = Codec::new(1, 1, None);
        let mut d = gcs.encode(&arm());
        d.extend(gcs.encode(&MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())));
        let out = vehicle.decode_datagram(&d);
        assert_eq!(out.frames.len(), 2, "{:?}", out.rejected);
        assert!(out.rejected.is_empty());
        assert_eq!(out.frames[0].header.system_id, 255);
        assert!(matches!(out.frames[0].msg, MavMessage::COMMAND_LONG(_)));
    }

    #[test]
    fn bad_input_is_classified() {
        let mut gcs = Codec::new(255, 190, None);
        let vehicle = Codec::new(1, 1, None);
        let good = gcs.encode(&arm());
        let cases: Vec<(Vec<u8>, Rejection)> = vec![
            (b"hello, autopilot".to_vec(), Rejection::Garbage),
            (vec![], Rejection::Garbage),
            (good[..good.len() - 3].to_vec(), Rejection::Truncated),
            (good[..5].to_vec(), Rejection::Truncated),
            (
                {
                    let mut g = good.clone();
                    let n = g.len();
                    g[n - 1] ^= 0xFF;
                    g
                },
                Rejection::BadCrc,
            ),
            (
                {
                    let mut g = good.clone();
                    g[7] = 0xAB; // message id 0x??00AB: not in common
                    g[8] = 0xCD;
                    g
                },
                Rejection::UnknownId,
            ),
        ];
        for (bytes, want) in cases {
            let out = vehicle.decode_datagram(&bytes);
            assert!(out.frames.is_empty());
            if bytes.is_empty() {
                assert!(out.rejected.is_empty());
                continue;
            }
            assert_eq!(out.rejected.len(), 1, "{bytes:?}");
            assert_eq!(out.rejected[0].0, want, "{bytes:?}");
        }
        // A good frame followed by junk: the frame is kept, the junk counted.
        let mut d = good.clone();
        d.extend_from_slice(b"junk");
        let out = vehicle.decode_datagram(&d);
        assert_eq!(out.frames.len(), 1);
        assert_eq!(out.rejected, vec![(Rejection::Garbage, None)]);
    }

    #[test]
    fn enum_out_of_range_is_malformed() {
        let vehicle = Codec::new(1, 1, None);
        // A COMMAND_LONG whose command field is 65535 (not a MAV_CMD): the frame and its CRC
        // are valid, the payload does not decode.
        let mut raw = MAVLinkV2MessageRaw::new();
        let header = MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 0,
        };
        raw.serialize_message(header, &arm());
        let mut bytes = raw.raw_bytes().to_vec();
        let len = bytes[1] as usize;
        bytes[10 + 28] = 0xFF;
        bytes[10 + 29] = 0xFF;
        let crc = mavlink::calculate_crc(&bytes[1..10 + len], MavMessage::extra_crc(76));
        bytes[10 + len..10 + len + 2].copy_from_slice(&crc.to_le_bytes());
        let out = vehicle.decode_datagram(&bytes);
        assert_eq!(out.rejected, vec![(Rejection::Malformed, Some(76))]);
    }

    #[test]
    fn signing_refuses_unsigned_wrong_key_and_replay() {
        let key = [7u8; 32];
        let vehicle = Codec::new(1, 1, Some(key));
        let mut unsigned = Codec::new(255, 190, None);
        let mut signed = Codec::new(255, 190, Some(key));
        let mut wrong = Codec::new(255, 190, Some([8u8; 32]));

        let out = vehicle.decode_datagram(&unsigned.encode(&arm()));
        assert_eq!(out.rejected, vec![(Rejection::Unsigned, Some(76))]);
        // Unsigned heartbeats pass (link discovery).
        let hb = unsigned.encode(&MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
        assert_eq!(vehicle.decode_datagram(&hb).frames.len(), 1);

        let out = vehicle.decode_datagram(&wrong.encode(&arm()));
        assert_eq!(out.rejected, vec![(Rejection::BadSignature, Some(76))]);

        let frame = signed.encode(&arm());
        assert_eq!(vehicle.decode_datagram(&frame).frames.len(), 1);
        let out = vehicle.decode_datagram(&frame);
        assert_eq!(out.rejected, vec![(Rejection::Replayed, Some(76))]);
        // The next signed frame has a newer timestamp and passes.
        assert_eq!(
            vehicle.decode_datagram(&signed.encode(&arm())).frames.len(),
            1
        );
    }

    #[test]
    fn key_file_formats() {
        let hex = "00".repeat(31) + "ff\n";
        assert_eq!(parse_signing_key(hex.as_bytes()).unwrap()[31], 0xFF);
        assert_eq!(parse_signing_key(&[3u8; 32]).unwrap(), [3u8; 32]);
        assert!(parse_signing_key(b"short").is_err());
        assert!(parse_signing_key(("zz".repeat(32)).as_bytes()).is_err());
    }
}
