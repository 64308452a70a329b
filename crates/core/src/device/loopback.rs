//! An in-memory serial line: two connected byte ports, for driving a device simulator from its
//! driver without a kernel pseudo-terminal (unit tests, benchmarks). Reads never block: an empty
//! line reads as `WouldBlock`, like a non-blocking serial port; an unplugged one as end of stream.

use std::collections::VecDeque;
use std::io::{ErrorKind, Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

#[derive(Default)]
struct Line {
    a_to_b: Mutex<VecDeque<u8>>,
    b_to_a: Mutex<VecDeque<u8>>,
    unplugged: AtomicBool,
}

/// One end of the line.
pub struct Port {
    line: Arc<Line>,
    is_a: bool,
}

/// Two connected ends: what one writes, the other reads.
pub fn pair() -> (Port, Port) {
    let line = Arc::new(Line::default());
    (Port { line: line.clone(), is_a: true }, Port { line, is_a: false })
}

impl Port {
    fn inbox(&self) -> &Mutex<VecDeque<u8>> {
        if self.is_a { &self.line.b_to_a } else { &self.line.a_to_b }
    }

    fn outbox(&self) -> &Mutex<VecDeque<u8>> {
        if self.is_a { &self.line.a_to_b } else { &self.line.b_to_a }
    }

    /// Pulls the cable: reads end, writes fail, on both ends.
    pub fn unplug(&self) {
        self.line.unplugged.store(true, Ordering::SeqCst);
    }

    /// Puts bytes on the line towards this end as if the peer had sent them (noise, garbage).
    pub fn inject(&self, bytes: &[u8]) {
        self.inbox().lock().expect("line lock").extend(bytes);
    }

    /// Everything waiting to be read at this end, taken.
    pub fn drain(&self) -> Vec<u8> {
        self.inbox().lock().expect("line lock").drain(..).collect()
    }

    /// Drops what waits at this end.
    pub fn clear(&self) {
        self.inbox().lock().expect("line lock").clear();
    }
}

impl Read for Port {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.line.unplugged.load(Ordering::SeqCst) {
            return Ok(0);
        }
        let mut q = self.inbox().lock().expect("line lock");
        if q.is_empty() {
            return Err(ErrorKind::WouldBlock.into());
        }
        let n = buf.len().min(q.len());
        for (b, v) in buf.iter_mut().zip(q.drain(..n)) {
            *b = v;
        }
        Ok(n)
    }
}

impl Write for Port {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.line.unplugged.load(Ordering::SeqCst) {
            return Err(ErrorKind::BrokenPipe.into());
        }
        self.outbox().lock().expect("line lock").extend(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_one_end_writes_the_other_reads() {
        let (mut a, mut b) = pair();
        a.write_all(b"hello").unwrap();
        let mut buf = [0u8; 8];
        assert_eq!(b.read(&mut buf).unwrap(), 5);
        assert_eq!(&buf[..5], b"hello");
        assert_eq!(b.read(&mut buf).unwrap_err().kind(), ErrorKind::WouldBlock);
        b.unplug();
        assert_eq!(a.read(&mut buf).unwrap(), 0);
        assert_eq!(a.write(b"x").unwrap_err().kind(), ErrorKind::BrokenPipe);
    }
}
