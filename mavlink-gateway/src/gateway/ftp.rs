//! MAVLink FTP, refused at once with the protocol's own NAK.

use mavlink::dialects::common::*;
use mavlink::MavHeader;

use super::Gateway;

impl Gateway {
    /// MAVLink FTP is not served (AUTOPILOT_VERSION does not claim it). Every request gets the
    /// protocol's own refusal at once, a NAK with `MAV_FTP_ERR_UNKNOWNCOMMAND`, so a client
    /// falls back without waiting for its time-out (MAVProxy then reads the parameters with
    /// PARAM_REQUEST_LIST). Session resets and terminations are ACKed: there is nothing open.
    pub(super) fn ftp_refuse(&mut self, header: MavHeader, f: &FILE_TRANSFER_PROTOCOL_DATA) {
        // Header of the FTP payload: seq (u16 LE), session, opcode, size, req_opcode,
        // burst_complete, padding, offset (u32 LE), then data.
        const TERMINATE_SESSION: u8 = 1;
        const RESET_SESSIONS: u8 = 2;
        const ACK: u8 = 128;
        const NAK: u8 = 129;
        const ERR_UNKNOWN_COMMAND: u8 = 7;
        let seq = u16::from_le_bytes([f.payload[0], f.payload[1]]).wrapping_add(1);
        let (session, opcode) = (f.payload[2], f.payload[3]);
        let mut payload = [0u8; 251];
        payload[..2].copy_from_slice(&seq.to_le_bytes());
        payload[2] = session;
        payload[5] = opcode;
        if matches!(opcode, TERMINATE_SESSION | RESET_SESSIONS) {
            payload[3] = ACK;
        } else {
            payload[3] = NAK;
            payload[4] = 1;
            payload[12] = ERR_UNKNOWN_COMMAND;
        }
        log::debug!("MAVLink FTP opcode {opcode} refused (not served)");
        self.out.push(MavMessage::FILE_TRANSFER_PROTOCOL(
            FILE_TRANSFER_PROTOCOL_DATA {
                target_network: 0,
                target_system: header.system_id as u8,
                target_component: header.component_id,
                payload,
            },
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::super::testkit::*;
    use super::super::Gateway;
    use mavlink::dialects::common::*;

    #[test]
    fn ftp_is_refused_at_once_with_the_protocols_nak() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let ftp = |seq: u16, opcode: u8| {
            let mut payload = [0u8; 251];
            payload[..2].copy_from_slice(&seq.to_le_bytes());
            payload[2] = 3; // session
            payload[3] = opcode;
            MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
                target_network: 0,
                target_system: 1,
                target_component: 1,
                payload,
            })
        };
        let reply = |out: Vec<MavMessage>| match out.as_slice() {
            [MavMessage::FILE_TRANSFER_PROTOCOL(r)] => r.clone(),
            other => panic!("expected one FTP reply, got {other:?}"),
        };
        // OpenFileRO (4), as MAVProxy sends for @PARAM/param.pck: NAK, UnknownCommand.
        let r = reply(g.send(&mut gw, &mut v, ftp(65535, 4)));
        assert_eq!((r.target_system, r.target_component), (255, 190));
        assert_eq!(
            u16::from_le_bytes([r.payload[0], r.payload[1]]),
            0,
            "seq + 1 wraps"
        );
        assert_eq!(&r.payload[2..6], &[3, 129, 1, 4]); // session, NAK, size, req_opcode
        assert_eq!(r.payload[12], 7);
        // TerminateSession (1): ACK, no data.
        let r = reply(g.send(&mut gw, &mut v, ftp(9, 1)));
        assert_eq!(u16::from_le_bytes([r.payload[0], r.payload[1]]), 10);
        assert_eq!(&r.payload[2..6], &[3, 128, 0, 1]);
        assert_eq!(gw.counters().ignored, 0);
    }
}
