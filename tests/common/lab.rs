//! Recordings in the lab's layouts, generated: the newer files are not in `../shared/data`, so
//! their fixtures are built from their description (issue 19).

use orthotact::session::lab_timestamp;

/// The four header variants seen in the lab's newer files.
pub const NEWER_HEADERS: [&str; 4] = [
    "gt,time_elapsed,current_time,current_task,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7,emg_timer_stamp",
    "gt,time_elapsed,current_time,current_task,futek,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7,emg_timer_stamp,motor_position",
    "gt,time_elapsed,current_time,current_task,motor_position,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7,emg_timer_stamp,futek",
    "gt,time_elapsed,current_time,current_task,motor_position,futek,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7,emg_timer_stamp",
];

/// Local wall time (`YYYYMMDDHHMMSSmmm`) of unix `ns` at `offset_h` hours from UTC.
pub fn local_stamp(ns: i128, offset_h: i128) -> String {
    lab_timestamp(ns + offset_h * 3_600_000_000_000)
}

/// A file of the newer layout: `n` rows of raw signed EMG at 199.5 Hz, delivered in packets of
/// two (stamp gaps alternate 0.45 ms and ~9.6 ms), two relax–open–relax–close rounds, `current_time` in
/// local time at `offset_h`, `futek` a force, `motor_position` empty, `current_task` `None`.
pub fn newer_layout_file(header: &str, n: usize, start_ns: i128, offset_h: i128) -> String {
    let cols: Vec<&str> = header.split(',').collect();
    let period = 1e9 / 199.5;
    let mut text = format!("{header}\n");
    for i in 0..n {
        // The packet's two samples arrive together: the second 0.45 ms after the first.
        let arrival = ((i / 2) as f64 * 2.0 * period + (i % 2) as f64 * 0.45e6) as i128;
        let stamp = start_ns + arrival;
        // Two rounds of relax, open, relax, close.
        let gt = [0u8, 1, 0, 2][(i * 8 / n) % 4];
        let cells: Vec<String> = cols
            .iter()
            .map(|c| match *c {
                "gt" => gt.to_string(),
                "time_elapsed" => format!("{:.6}", 1.5 + arrival as f64 / 1e9),
                "current_time" => local_stamp(stamp, offset_h),
                "current_task" => "None".into(),
                "futek" => format!("{:.3}", (i as f64 * 0.1).sin() * 4.0 + 0.25),
                "motor_position" => String::new(),
                "emg_timer_stamp" => stamp.to_string(),
                emg => {
                    let ch: usize = emg[3..].parse().unwrap();
                    (((i * 7 + ch * 13) % 200) as i32 - 100 + gt as i32 * 10).clamp(-128, 127).to_string()
                }
            })
            .collect();
        text += &cells.join(",");
        text += "\n";
    }
    text
}

/// `text` (a lab file: header, then rows) with each data row's cells passed through `edit`
/// (its 1-based line number below the header, the cells); the header stays as it is.
pub fn rewrite_rows(text: &str, mut edit: impl FnMut(usize, &mut Vec<String>)) -> String {
    let mut lines = text.lines();
    let mut out = format!("{}\n", lines.next().unwrap_or_default());
    for (i, line) in lines.enumerate() {
        let mut cells: Vec<String> = line.split(',').map(str::to_owned).collect();
        edit(i + 1, &mut cells);
        out += &cells.join(",");
        out.push('\n');
    }
    out
}

/// The position of column `name` in `text`'s header.
pub fn column(text: &str, name: &str) -> usize {
    text.lines().next().unwrap_or_default().split(',').position(|c| c == name).expect("a column of the header")
}
