//! CDR, the ROS 2 wire format (OMG XCDR1 as rmw writes it): a 4-byte encapsulation header,
//! then fields in order, each primitive aligned to its size (at most 8) from the start of the
//! payload; strings as a `u32` length that counts a trailing NUL; sequences as a `u32` count.
//!
//! Written here rather than taken from the `cdr` crate: a reader of damaged logs must check
//! every length against the bytes that are actually there before allocating, and the `cdr`
//! crate allocates whatever a length field says (four bad bytes can ask for 4 GiB).

use thiserror::Error;

#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum CdrError {
    #[error("payload shorter than its 4-byte encapsulation header")]
    NoHeader,
    #[error("encapsulation {0:#06x} is not CDR (plain CDR_BE 0x0000 or CDR_LE 0x0001)")]
    Encapsulation(u16),
    #[error("{what} at byte {at} needs {need} bytes, only {have} remain")]
    Short { what: &'static str, at: usize, need: usize, have: usize },
    #[error("string at byte {0} is not NUL-terminated UTF-8")]
    BadString(usize),
}

/// Reads one CDR payload; every read is bounds-checked.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    buf: &'a [u8],
    /// Position within `buf`, which starts after the encapsulation header.
    pos: usize,
    little: bool,
}

impl<'a> CdrReader<'a> {
    pub fn new(payload: &'a [u8]) -> Result<Self, CdrError> {
        if payload.len() < 4 {
            return Err(CdrError::NoHeader);
        }
        let little = match u16::from_be_bytes([payload[0], payload[1]]) {
            0x0000 => false,
            0x0001 => true,
            other => return Err(CdrError::Encapsulation(other)),
        };
        Ok(Self { buf: &payload[4..], pos: 0, little })
    }

    fn take(&mut self, n: usize, align: usize, what: &'static str) -> Result<&'a [u8], CdrError> {
        let start = self.pos.next_multiple_of(align);
        let end = start.checked_add(n).filter(|&e| e <= self.buf.len()).ok_or(CdrError::Short {
            what,
            at: start + 4,
            need: n,
            have: self.buf.len().saturating_sub(start),
        })?;
        self.pos = end;
        Ok(&self.buf[start..end])
    }

    pub fn u8(&mut self) -> Result<u8, CdrError> {
        Ok(self.take(1, 1, "uint8")?[0])
    }

    pub fn bool(&mut self) -> Result<bool, CdrError> {
        Ok(self.u8()? != 0)
    }

    pub fn u32(&mut self) -> Result<u32, CdrError> {
        let b: [u8; 4] = self.take(4, 4, "uint32")?.try_into().unwrap_or_default();
        Ok(if self.little { u32::from_le_bytes(b) } else { u32::from_be_bytes(b) })
    }

    pub fn i32(&mut self) -> Result<i32, CdrError> {
        Ok(self.u32()? as i32)
    }

    pub fn f32(&mut self) -> Result<f32, CdrError> {
        Ok(f32::from_bits(self.u32()?))
    }

    pub fn f64(&mut self) -> Result<f64, CdrError> {
        let b: [u8; 8] = self.take(8, 8, "float64")?.try_into().unwrap_or_default();
        Ok(f64::from_bits(if self.little { u64::from_le_bytes(b) } else { u64::from_be_bytes(b) }))
    }

    pub fn string(&mut self) -> Result<String, CdrError> {
        let at = self.pos + 4;
        let n = self.u32()? as usize;
        let bytes = self.take(n, 1, "string")?;
        match bytes.split_last() {
            Some((0, text)) => std::str::from_utf8(text).map(str::to_owned).map_err(|_| CdrError::BadString(at)),
            // An empty string may be written with length 0 by some writers.
            None => Ok(String::new()),
            Some(_) => Err(CdrError::BadString(at)),
        }
    }

    /// A sequence length, checked against the bytes left at `min_size` bytes per element so
    /// that a bad count cannot make the caller allocate.
    pub fn seq_len(&mut self, min_size: usize) -> Result<usize, CdrError> {
        let at = self.pos;
        let n = self.u32()? as usize;
        let have = self.buf.len() - self.pos;
        if n.saturating_mul(min_size.max(1)) > have {
            return Err(CdrError::Short {
                what: "sequence",
                at: at + 4,
                need: n.saturating_mul(min_size.max(1)),
                have,
            });
        }
        Ok(n)
    }

    /// `uint8[]`, borrowed from the payload.
    pub fn bytes(&mut self) -> Result<&'a [u8], CdrError> {
        let n = self.seq_len(1)?;
        self.take(n, 1, "uint8[]")
    }

    pub fn f64_seq(&mut self) -> Result<Vec<f64>, CdrError> {
        let n = self.seq_len(8)?;
        if n == 0 {
            return Ok(Vec::new());
        }
        let raw = self.take(8 * n, 8, "float64[]")?;
        let little = self.little;
        Ok(raw
            .chunks_exact(8)
            .map(|c| {
                let b: [u8; 8] = c.try_into().unwrap_or_default();
                f64::from_bits(if little { u64::from_le_bytes(b) } else { u64::from_be_bytes(b) })
            })
            .collect())
    }

    pub fn string_seq(&mut self) -> Result<Vec<String>, CdrError> {
        let n = self.seq_len(5)?;
        (0..n).map(|_| self.string()).collect()
    }
}

/// Writes one little-endian CDR payload, header included.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    pub fn new() -> Self {
        Self { buf: vec![0x00, 0x01, 0x00, 0x00] }
    }

    fn align(&mut self, n: usize) {
        let pos = self.buf.len() - 4;
        self.buf.resize(4 + pos.next_multiple_of(n), 0);
    }

    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn i32(&mut self, v: i32) {
        self.u32(v as u32);
    }

    pub fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }

    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    pub fn bytes(&mut self, b: &[u8]) {
        self.u32(b.len() as u32);
        self.buf.extend_from_slice(b);
    }

    pub fn f64_seq(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for &x in v {
            self.f64(x);
        }
    }

    pub fn string_seq(&mut self, v: &[String]) {
        self.u32(v.len() as u32);
        for s in v {
            self.string(s);
        }
    }

    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_is_from_the_payload_start() {
        let mut w = CdrWriter::new();
        w.u8(7);
        w.f64(1.5);
        w.string("ab");
        w.u32(9);
        let b = w.finish();
        // header, u8, 7 pad, f64, u32 len 3, "ab\0", 1 pad, u32.
        assert_eq!(b.len(), 4 + 1 + 7 + 8 + 4 + 3 + 1 + 4);
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(
            (r.u8().unwrap(), r.f64().unwrap(), r.string().unwrap(), r.u32().unwrap()),
            (7, 1.5, "ab".into(), 9)
        );
        assert!(r.u8().is_err());
    }

    #[test]
    fn lengths_are_checked_before_use() {
        let mut w = CdrWriter::new();
        w.u32(u32::MAX);
        let b = w.finish();
        assert!(matches!(CdrReader::new(&b).unwrap().bytes(), Err(CdrError::Short { .. })));
        assert!(matches!(CdrReader::new(&b).unwrap().string_seq(), Err(CdrError::Short { .. })));
        assert!(matches!(CdrReader::new(&b).unwrap().string(), Err(CdrError::Short { .. })));
        assert_eq!(CdrReader::new(&[0, 1]).unwrap_err(), CdrError::NoHeader);
        assert_eq!(CdrReader::new(&[0, 7, 0, 0]).unwrap_err(), CdrError::Encapsulation(7));
    }

    #[test]
    fn big_endian_payloads_read() {
        let b = [0u8, 0, 0, 0, 0, 0, 0, 5, 0, 0, 0, 0, 0x3f, 0xf0, 0, 0, 0, 0, 0, 0];
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.u32().unwrap(), 5);
        assert_eq!(r.f64().unwrap(), 1.0);
    }
}
