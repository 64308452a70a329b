//! BGAPI v1 codec for the BLED112 dongle, and the Myo armband's attribute layout on top of it.
//!
//! Byte-level contract: `shared/notes/myo-bgapi.md`. Three layers, each usable on its own:
//!
//! * `frame`: [`Frame`], one BGAPI message (4-byte header + payload), encoded with [`Frame::encode`].
//! * `parser`: [`Parser`] turns the dongle's byte stream back into frames, resynchronising after
//!   garbage and timing out half-received frames, and never panicking whatever it is fed.
//! * `messages`: [`Command`] (host → dongle), [`Response`] and [`Event`] (dongle → host), each
//!   with `to_frame` and `from_frame`, so the driver and the simulated dongle share one codec.
//!   [`Inbound`] sorts what the host receives into responses and events.
//! * `myo`: the Myo's attribute layout (handles, mode bytes, command-characteristic payloads,
//!   sample decoders).
//!
//! Nothing here does I/O or reads a clock: the caller passes arrival times in.

mod frame;
mod messages;
mod myo;
mod parser;

pub use frame::*;
pub use messages::*;
pub use myo::*;
pub use parser::*;

use crate::clock::Nanos;
use crate::vocab::BdAddr;
use std::collections::VecDeque;
use std::fmt;

#[cfg(test)]
mod tests {
    use super::*;

    const CC: u8 = 0xCC;
    const MS: Nanos = 1_000_000;

    /// "00 09 04 05" → bytes, so the worked frames read as in the notes.
    fn hex(s: &str) -> Vec<u8> {
        s.split_whitespace().map(|b| u8::from_str_radix(b, 16).unwrap()).collect()
    }

    fn parse_all(bytes: &[u8]) -> (Vec<Frame>, ParserStats) {
        let mut p = Parser::new();
        p.push(bytes, 0);
        (p.frames().collect(), p.stats())
    }

    /// Encodes, checks the bytes, parses them back as a single frame.
    fn round_trip(frame: &Frame, wire: &[u8]) {
        assert_eq!(frame.encode(), wire);
        let (frames, stats) = parse_all(wire);
        assert_eq!(frames, std::slice::from_ref(frame));
        assert_eq!(stats, ParserStats { frames: 1, ..ParserStats::default() });
    }

    #[test]
    fn raw_mode_command_write_matches_the_worked_frame() {
        let cmd = Command::AttWrite {
            connection: CC,
            handle: handle::COMMAND,
            data: set_mode(EmgMode::Raw200Hz, ImuMode::Data, ClassifierMode::Off).to_vec(),
        };
        let wire = hex("00 09 04 05 CC 19 00 05 01 03 03 01 00");
        round_trip(&cmd.to_frame(), &wire);
        assert_eq!(Command::from_frame(&cmd.to_frame()), Ok(cmd));
    }

    #[test]
    fn subscribe_emg0_and_its_response_and_completion_match_the_worked_frames() {
        let cmd =
            Command::AttWrite { connection: CC, handle: handle::EMG_CCCD[0], data: ENABLE_NOTIFICATIONS.to_vec() };
        round_trip(&cmd.to_frame(), &hex("00 06 04 05 CC 2C 00 02 01 00"));

        let rsp = Response::AttWrite { connection: CC, result: 0 };
        let done = Event::AttProcedureCompleted { connection: CC, result: 0, handle: 0x2C };
        let wire = hex("00 03 04 05 CC 00 00 80 05 04 01 CC 00 00 2C 00");
        assert_eq!([rsp.to_frame().encode(), done.to_frame().encode()].concat(), wire);
        let (frames, _) = parse_all(&wire);
        let inbound: Vec<_> = frames.iter().map(|f| Inbound::from_frame(f).unwrap()).collect();
        assert_eq!(inbound, [Inbound::Response(rsp), Inbound::Event(done)]);
        assert!(rsp.answers(&cmd));
        assert_eq!(rsp.result(), 0);
    }

    #[test]
    fn emg_notification_decodes_to_two_known_samples() {
        let data = hex("01 FF 7F 80 00 10 F0 05 FE 02 81 7E 40 C0 00 FF");
        let wire = [hex("80 15 04 05 CC 2B 00 01 10"), data.clone()].concat();
        let evt = Event::AttAttributeValue { connection: CC, handle: 0x2B, att_type: ATT_TYPE_NOTIFY, value: data };
        round_trip(&evt.to_frame(), &wire);
        let Event::AttAttributeValue { handle, value, .. } = Event::from_frame(&evt.to_frame()).unwrap() else {
            panic!("not an attribute value")
        };
        assert!(is_emg_handle(handle));
        assert_eq!(decode_emg(&value), Some([[1, -1, 127, -128, 0, 16, -16, 5], [-2, 2, -127, 126, 64, -64, 0, -1]]));
        assert_eq!(decode_emg(&value[..15]), None);
    }

    #[test]
    fn emg50_notification_decodes_eight_channels() {
        let data = hex("01 00 FF 00 00 01 34 12 FF FF 00 00 10 00 00 80 07");
        let wire = [hex("80 16 04 05 CC 27 00 01 11"), data.clone()].concat();
        let evt = Event::AttAttributeValue { connection: CC, handle: handle::EMG50, att_type: 1, value: data.clone() };
        round_trip(&evt.to_frame(), &wire);
        assert_eq!(decode_emg50(&data), Some([1, 255, 256, 0x1234, 0xFFFF, 0, 16, 0x8000]));
        assert_eq!(decode_emg50(&data[..16]), None);
        assert!(!is_emg_handle(handle::EMG50));
    }

    #[test]
    fn imu_notification_frames() {
        let data: Vec<u8> = (0..20).collect();
        let wire = [hex("80 19 04 05 CC 1C 00 01 14"), data.clone()].concat();
        let evt = Event::AttAttributeValue { connection: CC, handle: handle::IMU, att_type: 1, value: data };
        round_trip(&evt.to_frame(), &wire);
    }

    #[test]
    fn firmware_read_result_decodes() {
        let data = hex("01 00 05 00 B2 07 02 00");
        let wire = [hex("80 0D 04 05 CC 17 00 00 08"), data.clone()].concat();
        let evt =
            Event::AttAttributeValue { connection: CC, handle: handle::FIRMWARE, att_type: ATT_TYPE_READ, value: data };
        round_trip(&evt.to_frame(), &wire);
        let fw = decode_firmware(&hex("01 00 05 00 B2 07 02 00")).unwrap();
        assert_eq!(fw, Firmware { major: 1, minor: 5, patch: 1970, hardware: 2 });
        assert_eq!(fw.to_string(), "1.5.1970 (hardware rev 2)");
        assert_eq!(decode_firmware(&[0; 7]), None);
    }

    #[test]
    fn myo_command_payloads() {
        assert_eq!(set_mode(EmgMode::Rectified50Hz, ImuMode::Off, ClassifierMode::On), [1, 3, 1, 0, 1]);
        assert_eq!(set_mode(EmgMode::Filtered200Hz, ImuMode::Off, ClassifierMode::Off), [1, 3, 2, 0, 0]);
        assert_eq!(vibrate(Vibration::Medium), [3, 1, 2]);
        assert_eq!(never_sleep(), [9, 1, 1]);
        assert_eq!(EmgMode::Raw200Hz.cccds(), [0x2C, 0x2F, 0x32, 0x35]);
        assert_eq!(EmgMode::Rectified50Hz.cccds(), [0x28]);
        assert!([0x2B, 0x2E, 0x31, 0x34].into_iter().all(is_emg_handle));
        assert!(![0x2C, 0x27, 0x1C, 0x19].into_iter().any(is_emg_handle));
    }

    #[test]
    fn myo_is_recognised_by_the_end_of_its_scan_data() {
        let myo = [hex("02 01 06 11"), MYO_SCAN_SUFFIX.to_vec()].concat();
        assert!(is_myo(&myo));
        assert!(is_myo(&MYO_SCAN_SUFFIX));
        assert!(!is_myo(&myo[..myo.len() - 1]));
        assert!(!is_myo(&[]));
        assert_eq!(MYO_SCAN_SUFFIX[1..], MYO_SERVICE_UUID);
        let scan = Event::GapScanResponse {
            rssi: -60,
            packet_type: 0,
            sender: BdAddr([0x11, 0x22, 0x33, 0x44, 0x55, 0x66]),
            address_type: 0,
            bond: 0xFF,
            data: myo,
        };
        let back = Event::from_frame(&scan.to_frame()).unwrap();
        assert_eq!(back, scan);
        let Event::GapScanResponse { sender, data, rssi, .. } = back else { unreachable!() };
        assert!(is_myo(&data));
        assert_eq!(rssi, -60);
        assert_eq!(sender.to_string(), "66:55:44:33:22:11");
    }

    #[test]
    fn every_message_round_trips() {
        let addr = BdAddr([1, 2, 3, 4, 5, 6]);
        let commands = [
            Command::GapEndProcedure,
            Command::GapDiscover { mode: DISCOVER_GENERIC },
            Command::connect_myo(addr, 0),
            Command::ConnectionDisconnect { connection: 2 },
            Command::AttReadByHandle { connection: CC, handle: handle::FIRMWARE },
            Command::AttWrite { connection: CC, handle: handle::COMMAND, data: never_sleep().to_vec() },
            Command::AttWrite { connection: 0, handle: 0xFFFF, data: vec![] },
        ];
        for c in &commands {
            let f = c.to_frame();
            assert_eq!(f.kind, Kind::Command);
            assert_eq!(Command::from_frame(&f).as_ref(), Ok(c));
        }
        assert_eq!(commands[2].to_frame().encode(), hex("00 0F 06 03 01 02 03 04 05 06 00 06 00 06 00 40 00 00 00"));
        assert_eq!(commands[0].to_frame().encode(), hex("00 00 06 04"));
        assert_eq!(commands[1].to_frame().encode(), hex("00 01 06 02 01"));

        let responses = [
            Response::GapEndProcedure { result: 0x0181 },
            Response::GapDiscover { result: 0 },
            Response::GapConnectDirect { result: 0, connection: CC },
            Response::ConnectionDisconnect { connection: 1, result: 0x0186 },
            Response::AttReadByHandle { connection: CC, result: 0 },
            Response::AttWrite { connection: CC, result: 0 },
        ];
        for (r, c) in responses.iter().zip(&commands) {
            assert!(r.answers(c));
            assert_eq!(Response::from_frame(&r.to_frame()), Ok(*r));
            assert_eq!(Inbound::from_frame(&r.to_frame()), Ok(Inbound::Response(*r)));
        }
        assert_eq!(responses[2].to_frame().encode(), hex("00 03 06 03 00 00 CC"));
        assert_eq!(responses[0].result(), 0x0181);

        let events = [
            Event::ConnectionStatus {
                connection: CC,
                flags: FLAG_CONNECTED | FLAG_COMPLETED,
                address: addr,
                address_type: 0,
                interval: 6,
                timeout: 64,
                latency: 0,
                bonding: 0xFF,
            },
            Event::ConnectionDisconnected { connection: CC, reason: 0x0208 },
            Event::AttProcedureCompleted { connection: CC, result: 0, handle: 0x19 },
            Event::AttAttributeValue { connection: CC, handle: 0x11, att_type: ATT_TYPE_READ, value: vec![87] },
        ];
        for e in &events {
            assert_eq!(Event::from_frame(&e.to_frame()).as_ref(), Ok(e));
            assert_eq!(Inbound::from_frame(&e.to_frame()), Ok(Inbound::Event(e.clone())));
        }
        assert_eq!(events[0].to_frame().encode(), hex("80 10 03 00 CC 05 01 02 03 04 05 06 00 06 00 40 00 00 00 FF"));
        assert_eq!(events[1].to_frame().encode(), hex("80 03 03 04 CC 08 02"));
    }

    #[test]
    fn decoding_errors_are_typed() {
        let f = |kind, class, id, p: &str| Frame::new(kind, class, id, hex(p));
        use DecodeError::*;
        assert_eq!(
            Event::from_frame(&f(Kind::Event, 4, 5, "CC 2B")),
            Err(Short { message: "attclient attribute value", len: 2 })
        );
        assert_eq!(
            Event::from_frame(&f(Kind::Event, 4, 5, "CC 2B 00 01 03 01 02")),
            Err(ArrayLength { message: "attclient attribute value", declared: 3, available: 2 })
        );
        assert_eq!(
            Event::from_frame(&f(Kind::Event, 4, 5, "CC 2B 00 01 01 01 02")),
            Err(ArrayLength { message: "attclient attribute value", declared: 1, available: 2 })
        );
        assert_eq!(
            Response::from_frame(&f(Kind::Command, 6, 4, "00 00 00")),
            Err(Trailing { message: "gap end procedure response", extra: 1 })
        );
        assert_eq!(Inbound::from_frame(&f(Kind::Event, 0, 0, "")), Err(Unknown { kind: Kind::Event, class: 0, id: 0 }));
        // Kind matters: a response frame is not an event, an event is not a command.
        assert!(matches!(Event::from_frame(&f(Kind::Command, 4, 1, "CC 00 00 2C 00")), Err(Unknown { .. })));
        assert!(matches!(Command::from_frame(&f(Kind::Event, 4, 5, "CC 19 00 00")), Err(Unknown { .. })));
        assert!(Short { message: "x", len: 1 }.to_string().contains("too short"));
    }

    #[test]
    fn decoding_arbitrary_payloads_never_panics() {
        let mut rng = XorShift(0x5eed_0001);
        for _ in 0..20_000 {
            let kind = if rng.below(2) == 0 { Kind::Command } else { Kind::Event };
            let len = rng.below(40);
            let payload = (0..len).map(|_| rng.byte()).collect();
            let frame = Frame::new(kind, rng.below(8) as u8, rng.below(7) as u8, payload);
            // Whatever decodes must encode back to the same frame.
            if let Ok(c) = Command::from_frame(&frame) {
                assert_eq!(c.to_frame(), frame);
            }
            match Inbound::from_frame(&frame) {
                Ok(Inbound::Response(r)) => assert_eq!(r.to_frame(), frame),
                Ok(Inbound::Event(e)) => assert_eq!(e.to_frame(), frame),
                Err(_) => {}
            }
        }
    }

    #[test]
    fn frame_split_into_single_byte_pushes_is_reassembled() {
        let frames: Vec<Frame> = (0..3)
            .map(|i| {
                let evt = Event::AttAttributeValue {
                    connection: CC,
                    handle: handle::EMG[i],
                    att_type: 1,
                    value: vec![i as u8; 16],
                };
                evt.to_frame()
            })
            .collect();
        let wire: Vec<u8> = frames.iter().flat_map(Frame::encode).collect();
        let mut p = Parser::new();
        let mut got = Vec::new();
        for (i, b) in wire.iter().enumerate() {
            p.push(&[*b], i as Nanos * 100_000); // 0.1 ms apart: 2.5 ms per frame, well inside the timeout
            got.extend(p.next_frame());
        }
        assert_eq!(got, frames);
        assert_eq!(p.stats(), ParserStats { frames: 3, ..ParserStats::default() });
        assert_eq!(p.buffered(), 0);
    }

    #[test]
    fn half_frame_times_out_and_the_next_frame_survives() {
        let frame = Event::AttProcedureCompleted { connection: CC, result: 0, handle: 0x2C }.to_frame();
        let wire = frame.encode();
        let mut p = Parser::new();
        p.push(&wire[..5], 0);
        assert_eq!(p.buffered(), 5);
        // Exactly at the timeout the frame may still complete…
        assert!(!p.expire(DEFAULT_TIMEOUT_NS));
        // …past it, the half frame goes before the new bytes are looked at.
        p.push(&wire, DEFAULT_TIMEOUT_NS + 1);
        assert_eq!(p.frames().collect::<Vec<_>>(), [frame]);
        assert_eq!(p.stats(), ParserStats { frames: 1, bytes_dropped: 5, resyncs: 0, timeouts: 1 });
        assert_eq!(p.buffered(), 0);
    }

    #[test]
    fn timeout_runs_from_the_first_byte_of_the_frame() {
        let wire = Response::AttWrite { connection: CC, result: 0 }.to_frame().encode();
        let mut p = Parser::new();
        p.push(&wire[..2], 0);
        p.push(&wire[2..4], 40 * MS); // still within 50 ms of the first byte
        p.push(&wire[4..6], 51 * MS); // stale: the half frame goes, so `CC 00` is looked at afresh
        assert_eq!(p.next_frame(), None);
        // 4 bytes to the timeout, then `CC` skipped as garbage; `00` may start the next frame.
        assert_eq!(p.stats(), ParserStats { frames: 0, bytes_dropped: 5, resyncs: 1, timeouts: 1 });
        assert_eq!(p.buffered(), 1);
    }

    #[test]
    fn frame_swallowed_by_a_false_header_is_released_by_the_timeout() {
        // `00 40 04 05` looks like a header declaring 64 bytes; the real response behind it would
        // wait forever on a quiet line without the timeout.
        let rsp = Response::AttReadByHandle { connection: CC, result: 0 }.to_frame();
        let mut p = Parser::new();
        p.push(&[hex("00 40 04 05"), rsp.encode()].concat(), 0);
        assert_eq!(p.next_frame(), None);
        assert!(p.expire(60 * MS));
        assert_eq!(p.next_frame(), Some(rsp));
        assert_eq!(p.stats(), ParserStats { frames: 1, bytes_dropped: 4, resyncs: 0, timeouts: 1 });
        assert_eq!(p.buffered(), 0);
    }

    #[test]
    fn garbage_before_a_frame_is_skipped_and_counted() {
        let frame = Response::GapDiscover { result: 0 }.to_frame();
        // 0x00 0xFF: valid first byte but implausible length; 0x80 0x01 0x20: class 0x20 too high.
        let garbage = hex("FF 13 00 FF 80 01 20 7E");
        let (frames, stats) = parse_all(&[garbage.clone(), frame.encode(), garbage, frame.encode()].concat());
        assert_eq!(frames, [frame.clone(), frame]);
        assert_eq!(stats, ParserStats { frames: 2, bytes_dropped: 16, resyncs: 2, timeouts: 0 });
    }

    #[test]
    fn payload_cap_is_configurable() {
        // (0xFF filler, so the skipped payload holds no header of its own)
        let big = Frame::new(Kind::Event, 4, 5, vec![0xFF; 100]);
        let (frames, stats) = parse_all(&big.encode());
        assert!(frames.is_empty());
        assert_eq!(stats.bytes_dropped, 104);
        let mut p = Parser::with_config(ParserConfig { max_payload: 255, ..ParserConfig::default() });
        p.push(&big.encode(), 0);
        assert_eq!(p.next_frame(), Some(big));
    }

    /// xorshift64*: deterministic and good enough to shuffle test streams.
    struct XorShift(u64);

    impl XorShift {
        fn next_u64(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
        }
        fn below(&mut self, n: usize) -> usize {
            (self.next_u64() % n as u64) as usize
        }
        fn byte(&mut self) -> u8 {
            (self.next_u64() >> 56) as u8
        }
    }

    fn random_frame(rng: &mut XorShift) -> Frame {
        if rng.below(2) == 0 {
            let value = (0..16).map(|_| rng.byte()).collect();
            Event::AttAttributeValue { connection: CC, handle: handle::EMG[rng.below(4)], att_type: 1, value }
                .to_frame()
        } else {
            let kind = if rng.below(2) == 0 { Kind::Command } else { Kind::Event };
            let len = rng.below(DEFAULT_MAX_PAYLOAD + 1);
            let payload = (0..len).map(|_| rng.byte()).collect();
            Frame::new(kind, rng.below(MAX_CLASS as usize + 1) as u8, rng.byte(), payload)
        }
    }

    const FIRST_BYTES: [u8; 4] = [0x00, 0x80, 0x08, 0x88];

    /// A stream of ~1 MB: valid frames, and between some of them a run of garbage.
    struct Stream {
        bytes: Vec<u8>,
        frames: Vec<Frame>,
        garbage_bytes: u64,
        garbage_runs: u64,
    }

    fn stream(rng: &mut XorShift, garbage_byte: impl Fn(&mut XorShift, usize) -> u8) -> Stream {
        let mut s = Stream { bytes: Vec::new(), frames: Vec::new(), garbage_bytes: 0, garbage_runs: 0 };
        while s.bytes.len() < 1 << 20 {
            if rng.below(3) == 0 {
                let n = 1 + rng.below(200);
                s.bytes.extend((0..n).map(|i| garbage_byte(rng, i)));
                s.garbage_bytes += n as u64;
                s.garbage_runs += 1;
            }
            let f = random_frame(rng);
            f.encode_into(&mut s.bytes);
            s.frames.push(f);
        }
        s
    }

    /// Feeds `bytes` in random chunks (empty ones too), the clock creeping forward, with an
    /// occasional pause longer than the timeout when `pauses` is set.
    fn feed(rng: &mut XorShift, bytes: &[u8], pauses: bool) -> (Vec<Frame>, Parser) {
        let mut p = Parser::new();
        let (mut at, mut now, mut got) = (0, 0, Vec::new());
        while at < bytes.len() {
            let n = rng.below(300).min(bytes.len() - at);
            now += rng.below(1_000) as Nanos;
            if pauses && rng.below(200) == 0 {
                now += 2 * DEFAULT_TIMEOUT_NS;
            }
            p.push(&bytes[at..at + n], now);
            at += n;
            if rng.below(4) == 0 {
                got.extend(p.frames());
            }
        }
        got.extend(p.frames());
        (got, p)
    }

    fn bytes_accounted(frames: &[Frame], p: &Parser) -> u64 {
        let in_frames: usize = frames.iter().map(Frame::encoded_len).sum();
        in_frames as u64 + p.stats().bytes_dropped + p.buffered() as u64
    }

    #[test]
    fn fuzz_every_frame_is_recovered_in_order_when_garbage_holds_no_header_byte() {
        let mut rng = XorShift(0x0A7E_55ED);
        let s = stream(&mut rng, |rng, _| {
            loop {
                let b = rng.byte();
                if !FIRST_BYTES.contains(&b) {
                    break b;
                }
            }
        });
        let (got, p) = feed(&mut rng, &s.bytes, false);
        assert!(got == s.frames, "recovered {} of {} frames", got.len(), s.frames.len());
        let stats = p.stats();
        assert_eq!(stats.frames, s.frames.len() as u64);
        assert_eq!(stats.bytes_dropped, s.garbage_bytes);
        assert_eq!(stats.resyncs, s.garbage_runs);
        assert_eq!(stats.timeouts, 0);
        assert_eq!(p.buffered(), 0);
        assert_eq!(bytes_accounted(&got, &p), s.bytes.len() as u64);
    }

    #[test]
    fn fuzz_random_garbage_and_pauses_never_panic_and_stats_add_up() {
        let mut rng = XorShift(0xDEAD_BEEF_0BAD_F00D);
        // Garbage may hold header bytes anywhere but at its start; a false header inside it can
        // swallow the frame behind it, so valid frames come back as a subsequence, most of them.
        let s = stream(&mut rng, |rng, i| {
            loop {
                let b = rng.byte();
                if i > 0 || !FIRST_BYTES.contains(&b) {
                    break b;
                }
            }
        });
        let (got, p) = feed(&mut rng, &s.bytes, true);
        assert_eq!(bytes_accounted(&got, &p), s.bytes.len() as u64);
        assert_eq!(p.stats().frames, got.len() as u64);
        assert!(p.stats().timeouts > 0 && p.stats().resyncs > 0);

        // Match in order: a frame not found among the next few expected ones is a false frame.
        let (mut next, mut recovered) = (0, 0);
        for f in &got {
            if let Some(skip) = s.frames[next..].iter().take(64).position(|e| e == f) {
                next += skip + 1;
                recovered += 1;
            }
        }
        let share = recovered as f64 / s.frames.len() as f64;
        assert!(share > 0.97, "recovered only {recovered} of {} frames", s.frames.len());

        // Pure noise too: nothing to recover, nothing may panic, every byte is accounted for.
        let noise: Vec<u8> = (0..1 << 20).map(|_| rng.byte()).collect();
        let (got, p) = feed(&mut rng, &noise, true);
        assert_eq!(bytes_accounted(&got, &p), noise.len() as u64);
        assert!(p.buffered() < HEADER_LEN + DEFAULT_MAX_PAYLOAD);
    }
}
