//! XDF 1.0 (the Lab Streaming Layer's file format): `XDF:`, then chunks of
//! `[length bytes: 1|4|8][length][tag u16][content]`, little-endian throughout. The file holds a
//! FileHeader, two streams — `EMG` (8 × float32 at the nominal rate, channels `emg0..emg7`) and
//! `Markers` (strings, irregular: each cue with its label, each motor command, the operator's
//! marks, every fault and every attempt set aside) — their Samples chunks with a timestamp per
//! sample, and a StreamFooter for each.
//!
//! Timestamps are session seconds, one clock for both streams, so no ClockOffset chunks are
//! needed. Cues and motor commands are those of the exported attempts, so each one has EMG
//! around it; marks, faults and set-aside attempts are the whole session's, between recordings
//! too, as LabRecorder keeps a marker stream whatever else is recording.

use super::{ExportedFile, OutDir, Source, xml_escape};
use crate::session::SessionEvent;
use crate::vocab::CHANNELS;
use anyhow::Result;
use std::io::Write;

pub const FILE_HEADER: u16 = 1;
pub const STREAM_HEADER: u16 = 2;
pub const SAMPLES: u16 = 3;
pub const BOUNDARY: u16 = 5;
pub const STREAM_FOOTER: u16 = 6;

const EMG_STREAM: u32 = 1;
const MARKER_STREAM: u32 = 2;
/// Samples per EMG chunk: small enough for a reader to resync after a damaged chunk.
const CHUNK_SAMPLES: usize = 1000;
/// The Boundary chunk's fixed UUID (from the XDF specification).
const BOUNDARY_UUID: [u8; 16] =
    [0x43, 0xA5, 0x46, 0xDC, 0xCB, 0xF5, 0x41, 0x0F, 0xB3, 0x0E, 0xD5, 0x46, 0x73, 0x83, 0xCB, 0xE4];

/// One marker: session seconds and text, e.g. `cue:open:1` or `motor:close`.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    pub t: f64,
    pub text: String,
}

pub(super) fn write(src: &Source, out: &OutDir) -> Result<Vec<ExportedFile>> {
    let markers = markers(src);
    let samples: usize = src.recordings.iter().map(|r| r.samples.len()).sum();
    let name = format!("{}.xdf", src.file_stem());
    let path = out.write(&name, |w| {
        w.write_all(b"XDF:")?;
        chunk(w, FILE_HEADER, file_header(src).as_bytes())?;
        chunk(w, STREAM_HEADER, &with_stream(EMG_STREAM, emg_header(src).as_bytes()))?;
        chunk(w, STREAM_HEADER, &with_stream(MARKER_STREAM, marker_header(src).as_bytes()))?;
        for rec in &src.recordings {
            for start in (0..rec.samples.len()).step_by(CHUNK_SAMPLES) {
                let end = (start + CHUNK_SAMPLES).min(rec.samples.len());
                let mut body = Vec::with_capacity(16 + (end - start) * (9 + 4 * CHANNELS));
                varlen(&mut body, (end - start) as u64);
                for i in start..end {
                    body.push(8);
                    body.extend_from_slice(&rec.t_secs(i).to_le_bytes());
                    for v in rec.samples[i].emg {
                        body.extend_from_slice(&v.to_le_bytes());
                    }
                }
                chunk(w, SAMPLES, &with_stream(EMG_STREAM, &body))?;
            }
            chunk(w, BOUNDARY, &BOUNDARY_UUID)?;
        }
        if !markers.is_empty() {
            let mut body = Vec::new();
            varlen(&mut body, markers.len() as u64);
            for m in &markers {
                body.push(8);
                body.extend_from_slice(&m.t.to_le_bytes());
                varlen(&mut body, m.text.len() as u64);
                body.extend_from_slice(m.text.as_bytes());
            }
            chunk(w, SAMPLES, &with_stream(MARKER_STREAM, &body))?;
        }
        let emg_span = src
            .recordings
            .first()
            .zip(src.recordings.last())
            .map(|(first, last)| (first.t_secs(0), last.t_secs(last.samples.len().saturating_sub(1))));
        let marker_span = markers.first().zip(markers.last()).map(|(a, b)| (a.t, b.t));
        chunk(w, STREAM_FOOTER, &with_stream(EMG_STREAM, footer(emg_span, samples).as_bytes()))?;
        chunk(w, STREAM_FOOTER, &with_stream(MARKER_STREAM, footer(marker_span, markers.len()).as_bytes()))?;
        Ok(())
    })?;
    Ok(vec![ExportedFile {
        summary: format!(
            "{}: EMG {} samples in {} recordings at {} Hz, {} markers",
            path.display(),
            samples,
            src.recordings.len(),
            src.rate_hz(),
            markers.len()
        ),
        path,
    }])
}

/// The cues (`cue:<intent>:<label>`) and motor commands (`motor:<command>`) of the exported
/// recordings' attempts; the operator's marks (`marker[:<label>]`), the faults
/// (`emergency-stop`, `emergency-stop-released`, `alarm:<hazard>`, `fault:<what>`, `terminated:<signal>`)
/// and the attempts set aside (`<outcome>:<recording>#<attempt>`) of the whole session; in time
/// order.
pub fn markers(src: &Source) -> Vec<Marker> {
    use crate::protocol::RecordingOutcome;
    let signal = src.events_in_recordings().into_iter().filter_map(|e| {
        let text = match &e.event {
            SessionEvent::Cue { intent: Some(intent), label, .. } => format!("cue:{}:{label}", intent.name()),
            SessionEvent::Motor { command } => format!("motor:{}", command.name()),
            _ => return None,
        };
        Some(Marker { t: e.t?, text })
    });
    let session = src.events.iter().filter_map(|e| {
        let text = match &e.event {
            SessionEvent::Marker { label: Some(l) } => format!("marker:{l}"),
            SessionEvent::Marker { label: None } => "marker".to_owned(),
            SessionEvent::EmergencyStop { .. } => "emergency-stop".to_owned(),
            SessionEvent::EmergencyStopReleased {} => "emergency-stop-released".to_owned(),
            SessionEvent::Alarm { hazard } => format!("alarm:{}", hazard.name()),
            SessionEvent::Fault { what, .. } => format!("fault:{what}"),
            SessionEvent::Terminated { signal } => format!("terminated:{signal}"),
            SessionEvent::RecordingEnded { recording, attempt, outcome, .. } => {
                let outcome = match outcome {
                    RecordingOutcome::Completed => return None,
                    RecordingOutcome::Discarded => "discarded",
                    RecordingOutcome::Skipped => "skipped",
                    RecordingOutcome::Aborted => "aborted",
                };
                format!("{outcome}:{recording}#{attempt}")
            }
            _ => return None,
        };
        Some(Marker { t: e.t?, text })
    });
    let mut out: Vec<Marker> = signal.chain(session).collect();
    // Stable: at one instant, the signal's markers stay before the session's.
    out.sort_by(|a, b| a.t.total_cmp(&b.t));
    out
}

/// `[NumLengthBytes][Length][Tag][Content]`, the length counting tag and content.
fn chunk(w: &mut dyn Write, tag: u16, content: &[u8]) -> std::io::Result<()> {
    let mut head = Vec::with_capacity(11);
    varlen(&mut head, content.len() as u64 + 2);
    head.extend_from_slice(&tag.to_le_bytes());
    w.write_all(&head)?;
    w.write_all(content)
}

fn with_stream(id: u32, content: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(4 + content.len());
    out.extend_from_slice(&id.to_le_bytes());
    out.extend_from_slice(content);
    out
}

/// XDF's variable-length integer: a byte saying 1, 4 or 8, then the value in that many bytes.
pub fn varlen(out: &mut Vec<u8>, n: u64) {
    if n <= u8::MAX as u64 {
        out.extend_from_slice(&[1, n as u8]);
    } else if n <= u32::MAX as u64 {
        out.push(4);
        out.extend_from_slice(&(n as u32).to_le_bytes());
    } else {
        out.push(8);
        out.extend_from_slice(&n.to_le_bytes());
    }
}

fn file_header(src: &Source) -> String {
    let datetime = src.started_at.as_deref().map(|t| format!("<datetime>{}</datetime>", xml_escape(t)));
    format!("<?xml version=\"1.0\"?><info><version>1.0</version>{}</info>", datetime.unwrap_or_default())
}

fn stream_info(src: &Source, name: &str, kind: &str, channels: usize, rate: f64, format: &str, desc: &str) -> String {
    format!(
        "<?xml version=\"1.0\"?><info><name>{name}</name><type>{kind}</type><channel_count>{channels}</channel_count>\
         <nominal_srate>{rate}</nominal_srate><channel_format>{format}</channel_format>\
         <source_id>orthotact:{id}:{kind}</source_id><version>1.1</version><created_at>0</created_at>\
         <session_id>{id}</session_id><desc>{desc}</desc></info>",
        id = xml_escape(&src.id),
    )
}

fn emg_header(src: &Source) -> String {
    let channels: String = (0..CHANNELS)
        .map(|i| format!("<channel><label>emg{i}</label><type>EMG</type><unit>a.u.</unit></channel>"))
        .collect();
    let desc = format!(
        "<channels>{channels}</channels><acquisition><manufacturer>Thalmic Labs</manufacturer><model>Myo</model>\
         </acquisition><subject><id>{}</id></subject><protocol>{}</protocol>",
        xml_escape(&src.subject),
        xml_escape(&src.protocol_name)
    );
    stream_info(src, "orthotact EMG", "EMG", CHANNELS, src.rate_hz(), "float32", &desc)
}

fn marker_header(src: &Source) -> String {
    let desc = "<channels><channel><label>marker</label><type>Markers</type></channel></channels>\
                <syntax>cue:INTENT:LABEL (label 0 relax, 1 open, 2 close) or motor:COMMAND</syntax>";
    stream_info(src, "orthotact markers", "Markers", 1, 0.0, "string", desc)
}

fn footer(span: Option<(f64, f64)>, count: usize) -> String {
    let (first, last) = span.unwrap_or((0.0, 0.0));
    format!(
        "<?xml version=\"1.0\"?><info><first_timestamp>{first}</first_timestamp><last_timestamp>{last}</last_timestamp>\
         <sample_count>{count}</sample_count></info>"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_marks_and_set_aside_attempts_are_marked_between_recordings_too() {
        use crate::protocol::RecordingOutcome;
        use crate::session::LoggedEvent;
        use crate::vocab::Hazard;
        let at = |t: f64, event: SessionEvent| LoggedEvent { t: Some(t), unix_ns: None, event };
        let ended = |outcome| SessionEvent::RecordingEnded {
            recording: "arm-on-table_motor-off_1".into(),
            attempt: 1,
            outcome,
            file: String::new(),
            samples: 10,
        };
        // No recording was kept: every one of these falls outside the exported signal.
        let src = Source {
            id: "S1/2026-12-25_1".into(),
            subject: "S1".into(),
            unix_start_ns: None,
            started_at: None,
            protocol_name: "p".into(),
            recordings: Vec::new(),
            events: vec![
                at(
                    1.0,
                    SessionEvent::Cue {
                        recording: "arm-on-table_motor-off_1".into(),
                        index: 1,
                        intent: Some(crate::vocab::Intent::Open),
                        label: 1,
                        round: None,
                        seconds: 1.0,
                    },
                ),
                at(2.0, SessionEvent::EmergencyStop { ok: true }),
                at(2.0, ended(RecordingOutcome::Discarded)),
                at(3.0, SessionEvent::Alarm { hazard: Hazard::DecisionsStale }),
                at(4.0, SessionEvent::EmergencyStopReleased {}),
                at(5.0, SessionEvent::Marker { label: None }),
                at(6.0, SessionEvent::Fault { what: "armband silent".into(), motor: Some("held".into()) }),
                at(7.0, ended(RecordingOutcome::Completed)),
                at(8.0, SessionEvent::Terminated { signal: "SIGTERM".into() }),
            ],
            meta: serde_json::Value::Null,
            classes: Vec::new(),
        };
        let texts: Vec<(f64, String)> = markers(&src).into_iter().map(|m| (m.t, m.text)).collect();
        let want = [
            (2.0, "emergency-stop"),
            (2.0, "discarded:arm-on-table_motor-off_1#1"),
            (3.0, "alarm:decisions-stale"),
            (4.0, "emergency-stop-released"),
            (5.0, "marker"),
            (6.0, "fault:armband silent"),
            (8.0, "terminated:SIGTERM"),
        ];
        assert_eq!(texts, want.map(|(t, s)| (t, s.to_owned())), "no cue of an unexported attempt");
    }

    #[test]
    fn variable_length_integers_use_the_smallest_width() {
        let enc = |n| {
            let mut v = Vec::new();
            varlen(&mut v, n);
            v
        };
        assert_eq!(enc(5), vec![1, 5]);
        assert_eq!(enc(300), vec![4, 0x2c, 0x01, 0, 0]);
        assert_eq!(enc(1 << 33), vec![8, 0, 0, 0, 0, 2, 0, 0, 0]);
    }

    #[test]
    fn a_chunk_length_counts_its_tag() {
        let mut out = Vec::new();
        chunk(&mut out, FILE_HEADER, b"<info/>").unwrap();
        assert_eq!(out, [&[1u8, 9, 1, 0][..], b"<info/>"].concat());
    }
}
