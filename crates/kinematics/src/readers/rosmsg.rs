//! Hand-written decoders of the three ROS message types the recording readers use — `sensor_msgs/JointState`,
//! `sensor_msgs/Image` and `sensor_msgs/CompressedImage` — in both wire formats:
//!
//! - **ROS1** serialisation (ROS1 bags): little-endian, no alignment, `u32` length prefixes, strings without a
//!   terminator; the header is `uint32 seq, uint32 sec, uint32 nsec, string frame_id`.
//! - **CDR** (ROS 2 bags, `serialization_format: cdr`): a 4-byte encapsulation header (`00 00` big-endian or
//!   `00 01` little-endian, then two option bytes), then the fields, each primitive aligned to its own size
//!   relative to the end of that header (a sequence's elements are aligned only when it has some); strings carry
//!   their terminating NUL in their length; the header is `int32 sec, uint32 nanosec, string frame_id` (no `seq`).
//!   Up to 3 bytes of trailing padding are accepted.
//!
//! Every length is checked against the bytes left before anything is allocated; truncated data, impossible
//! lengths and unexplained trailing bytes are [`KinematicsError::Parse`] errors at the caller's `location`.

use crate::error::{KinematicsError, Result};

/// The wire format of a container's messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// ROS1 serialisation (ROS1 bags).
    Ros1,
    /// CDR with its encapsulation header (ROS 2 bags).
    Cdr,
}

/// A decoded `sensor_msgs/JointState` message.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JointStateMsg {
    /// Header sequence number (ROS1; 0 in ROS 2, whose header has none).
    pub seq: u32,
    /// Header stamp, whole seconds.
    pub stamp_sec: u32,
    /// Header stamp, nanoseconds within the second.
    pub stamp_nsec: u32,
    /// Header frame.
    pub frame_id: String,
    /// Joint names (may be empty).
    pub name: Vec<String>,
    /// Joint positions (rad, m).
    pub position: Vec<f64>,
    /// Joint velocities (may be empty).
    pub velocity: Vec<f64>,
    /// Joint efforts (may be empty).
    pub effort: Vec<f64>,
}

impl JointStateMsg {
    /// The header stamp in nanoseconds since the epoch (0 when unset).
    pub fn stamp_ns(&self) -> u64 {
        stamp_ns(self.stamp_sec, self.stamp_nsec)
    }
}

fn stamp_ns(sec: u32, nsec: u32) -> u64 {
    u64::from(sec) * 1_000_000_000 + u64::from(nsec)
}

/// A camera image's payload, as the message holds it (pixels are not decoded here).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ImagePayload {
    /// `sensor_msgs/Image`: rows of `step` bytes; `step * height <= data.len()` is checked, and for the
    /// encodings known here (`rgb8`, `bgr8`, `rgba8`, `bgra8`, `mono8`, `mono16`, `8UC1`, `8UC3`, `16UC1`, bayer)
    /// also `step >= width * bytes per pixel`.
    Raw {
        /// Columns.
        width: u32,
        /// Rows.
        height: u32,
        /// Pixel encoding (`rgb8`, `bgr8`, `mono8`, …).
        encoding: String,
        /// Multi-byte pixels stored big-endian.
        is_bigendian: bool,
        /// Bytes per row.
        step: u32,
        /// The pixel bytes.
        data: Vec<u8>,
    },
    /// `sensor_msgs/CompressedImage`: a compressed picture (`format` as the publisher wrote it: `png`, `jpeg`,
    /// `rgb8; jpeg compressed bgr8`, …).
    Compressed {
        /// The format string.
        format: String,
        /// The compressed bytes (never empty).
        data: Vec<u8>,
    },
}

/// A decoded image message: its header stamp and payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DecodedImage {
    /// Header stamp in nanoseconds since the epoch (0 when unset).
    pub stamp_ns: u64,
    /// Header frame.
    pub frame_id: String,
    /// The image.
    pub payload: ImagePayload,
}

/// Decodes a ROS1-serialised `sensor_msgs/JointState`.
pub fn decode_joint_state(data: &[u8], location: &str) -> Result<JointStateMsg> {
    decode_joint_state_as(Encoding::Ros1, data, location)
}

/// Decodes a `sensor_msgs/JointState` in either wire format.
pub fn decode_joint_state_as(
    encoding: Encoding,
    data: &[u8],
    location: &str,
) -> Result<JointStateMsg> {
    let mut r = WireReader::new(encoding, data, location, "JointState")?;
    let (seq, stamp_sec, stamp_nsec, frame_id) = r.header()?;
    let msg = JointStateMsg {
        seq,
        stamp_sec,
        stamp_nsec,
        frame_id,
        name: r.strings("name")?,
        position: r.f64s("position")?,
        velocity: r.f64s("velocity")?,
        effort: r.f64s("effort")?,
    };
    r.finish()?;
    Ok(msg)
}

/// Decodes a `sensor_msgs/Image` in either wire format and checks its size fields against its data.
pub fn decode_image(encoding: Encoding, data: &[u8], location: &str) -> Result<DecodedImage> {
    let mut r = WireReader::new(encoding, data, location, "Image")?;
    let (_, sec, nsec, frame_id) = r.header()?;
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    let pixel_encoding = r.string("encoding")?;
    let is_bigendian = r.u8("is_bigendian")? != 0;
    let step = r.u32("step")?;
    let pixels = r.bytes("data")?;
    r.finish()?;
    let needed = u64::from(step) * u64::from(height);
    if needed > pixels.len() as u64 {
        return Err(KinematicsError::parse(
            location,
            format!(
                "malformed Image: step {step} × height {height} = {needed} bytes but data holds {}",
                pixels.len()
            ),
        ));
    }
    if let Some(bpp) = bytes_per_pixel(&pixel_encoding) {
        let row = u64::from(width) * bpp;
        if u64::from(step) < row {
            return Err(KinematicsError::parse(
                location,
                format!(
                    "malformed Image: step {step} bytes is less than width {width} × {bpp} bytes per pixel of \
                     {pixel_encoding}"
                ),
            ));
        }
    }
    Ok(DecodedImage {
        stamp_ns: stamp_ns(sec, nsec),
        frame_id,
        payload: ImagePayload::Raw {
            width,
            height,
            encoding: pixel_encoding,
            is_bigendian,
            step,
            data: pixels,
        },
    })
}

/// Decodes a `sensor_msgs/CompressedImage` in either wire format (an empty `data` is an error).
pub fn decode_compressed_image(
    encoding: Encoding,
    data: &[u8],
    location: &str,
) -> Result<DecodedImage> {
    let mut r = WireReader::new(encoding, data, location, "CompressedImage")?;
    let (_, sec, nsec, frame_id) = r.header()?;
    let format = r.string("format")?;
    let bytes = r.bytes("data")?;
    r.finish()?;
    if bytes.is_empty() {
        return Err(KinematicsError::parse(
            location,
            format!("malformed CompressedImage: no data (format {format:?})"),
        ));
    }
    Ok(DecodedImage {
        stamp_ns: stamp_ns(sec, nsec),
        frame_id,
        payload: ImagePayload::Compressed {
            format,
            data: bytes,
        },
    })
}

/// Bytes per pixel of the `sensor_msgs/image_encodings` the reader checks rows against.
fn bytes_per_pixel(encoding: &str) -> Option<u64> {
    let e = encoding.to_ascii_lowercase();
    Some(match e.as_str() {
        "mono8" | "8uc1" | "8sc1" => 1,
        "mono16" | "16uc1" | "16sc1" => 2,
        "rgb8" | "bgr8" | "8uc3" => 3,
        "rgba8" | "bgra8" | "8uc4" => 4,
        "rgb16" | "bgr16" | "16uc3" => 6,
        "rgba16" | "bgra16" | "16uc4" => 8,
        "32fc1" => 4,
        _ if e.starts_with("bayer_") && e.ends_with('8') => 1,
        _ if e.starts_with("bayer_") && e.ends_with("16") => 2,
        _ => return None,
    })
}

/// A cursor over one message's bytes in one wire format.
struct WireReader<'a> {
    data: &'a [u8],
    pos: usize,
    /// Where alignment is measured from (the end of the CDR encapsulation header).
    origin: usize,
    encoding: Encoding,
    big_endian: bool,
    location: &'a str,
    type_name: &'static str,
}

impl<'a> WireReader<'a> {
    fn new(
        encoding: Encoding,
        data: &'a [u8],
        location: &'a str,
        type_name: &'static str,
    ) -> Result<Self> {
        let mut r = Self {
            data,
            pos: 0,
            origin: 0,
            encoding,
            big_endian: false,
            location,
            type_name,
        };
        if encoding == Encoding::Cdr {
            let head = r.take(4, "the CDR encapsulation header")?;
            r.big_endian = match (head.first(), head.get(1)) {
                (Some(0), Some(0)) => true,
                (Some(0), Some(1)) => false,
                _ => {
                    return Err(KinematicsError::parse(
                        location,
                        format!(
                            "{type_name}: CDR encapsulation {:02x} {:02x} is not plain CDR (expected 00 00 big-endian \
                             or 00 01 little-endian)",
                            head.first().copied().unwrap_or(0),
                            head.get(1).copied().unwrap_or(0)
                        ),
                    ))
                }
            };
            r.origin = 4;
        }
        Ok(r)
    }

    fn err(&self, message: String) -> KinematicsError {
        KinematicsError::parse(self.location, format!("{}: {message}", self.type_name))
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.data.len());
        match end.and_then(|e| self.data.get(self.pos..e).map(|s| (e, s))) {
            Some((e, s)) => {
                self.pos = e;
                Ok(s)
            }
            None => Err(KinematicsError::parse(
                self.location,
                format!(
                    "truncated {}: {what} needs {n} bytes at byte {} but the message has {} bytes",
                    self.type_name,
                    self.pos,
                    self.data.len()
                ),
            )),
        }
    }

    /// Skips CDR padding up to a multiple of `n` from the origin (nothing in ROS1).
    fn align(&mut self, n: usize, what: &str) -> Result<()> {
        if self.encoding == Encoding::Cdr {
            let rel = self.pos.saturating_sub(self.origin);
            let pad = (n - rel % n) % n;
            self.take(pad, what)?;
        }
        Ok(())
    }

    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N]> {
        self.align(N, what)?;
        let b = self.take(N, what)?;
        let mut a = [0u8; N];
        a.copy_from_slice(b);
        Ok(a)
    }

    fn u8(&mut self, what: &str) -> Result<u8> {
        Ok(self.array::<1>(what)?[0])
    }

    fn u32(&mut self, what: &str) -> Result<u32> {
        let a = self.array::<4>(what)?;
        Ok(if self.big_endian {
            u32::from_be_bytes(a)
        } else {
            u32::from_le_bytes(a)
        })
    }

    fn f64_from(&self, a: [u8; 8]) -> f64 {
        if self.big_endian {
            f64::from_be_bytes(a)
        } else {
            f64::from_le_bytes(a)
        }
    }

    fn len(&mut self, what: &str) -> Result<usize> {
        let n = self.u32(what)?;
        usize::try_from(n).map_err(|_| self.err(format!("{what}: length {n} too large")))
    }

    /// The header: (seq, sec, nsec, frame_id). ROS 2 has no `seq` (0) and a signed `sec`.
    fn header(&mut self) -> Result<(u32, u32, u32, String)> {
        let seq = match self.encoding {
            Encoding::Ros1 => self.u32("header.seq")?,
            Encoding::Cdr => 0,
        };
        let sec = self.u32("header.stamp.sec")?;
        if self.encoding == Encoding::Cdr && sec > i32::MAX as u32 {
            return Err(self.err(format!(
                "header.stamp.sec is {}, a time before 1970",
                sec as i32
            )));
        }
        let nsec = self.u32("header.stamp.nanosec")?;
        if nsec >= 1_000_000_000 {
            return Err(self.err(format!("header.stamp nanoseconds {nsec} is not below 10⁹")));
        }
        let frame = self.string("header.frame_id")?;
        Ok((seq, sec, nsec, frame))
    }

    fn string(&mut self, what: &str) -> Result<String> {
        let n = self.len(what)?;
        let mut b = self.take(n, what)?;
        if self.encoding == Encoding::Cdr {
            // The length counts the terminating NUL (an empty string may still come as length 0).
            if let Some((0, rest)) = b.split_last() {
                b = rest;
            }
        }
        Ok(String::from_utf8_lossy(b).into_owned())
    }

    fn strings(&mut self, what: &str) -> Result<Vec<String>> {
        let n = self.len(what)?;
        // Each string takes at least its 4-byte length: bound the allocation by the bytes left.
        let mut out = Vec::with_capacity(n.min(self.data.len().saturating_sub(self.pos) / 4));
        for i in 0..n {
            out.push(self.string(&format!("{what}[{i}]"))?);
        }
        Ok(out)
    }

    fn f64s(&mut self, what: &str) -> Result<Vec<f64>> {
        let n = self.len(what)?;
        if n == 0 {
            return Ok(Vec::new());
        }
        self.align(8, what)?;
        let bytes = n
            .checked_mul(8)
            .ok_or_else(|| self.err(format!("{what} claims {n} values")))?;
        let b = self.take(bytes, &format!("{what} ({n} float64 values)"))?;
        Ok(b.chunks_exact(8)
            .map(|c| {
                let mut a = [0u8; 8];
                a.copy_from_slice(c);
                self.f64_from(a)
            })
            .collect())
    }

    fn bytes(&mut self, what: &str) -> Result<Vec<u8>> {
        let n = self.len(what)?;
        Ok(self.take(n, &format!("{what} ({n} bytes)"))?.to_vec())
    }

    /// Refuses bytes left after the last field (CDR: more than 3 bytes of padding).
    fn finish(&self) -> Result<()> {
        let left = self.data.len().saturating_sub(self.pos);
        let allowed = match self.encoding {
            Encoding::Ros1 => 0,
            Encoding::Cdr => 3,
        };
        if left > allowed {
            return Err(KinematicsError::parse(
                self.location,
                format!(
                    "{left} bytes left after the {} fields ({} bytes); is this really a sensor_msgs/{}?",
                    self.type_name, self.pos, self.type_name
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A CDR little-endian JointState written by hand: header stamp (5, 7), frame "", one name "a", one position.
    #[test]
    fn cdr_alignment_by_hand() {
        let mut b = vec![0u8, 1, 0, 0];
        b.extend(5i32.to_le_bytes());
        b.extend(7u32.to_le_bytes());
        b.extend(1u32.to_le_bytes()); // frame_id: length 1 (the NUL)
        b.push(0);
        b.extend([0u8; 3]); // pad to 4 (relative offset 13 → 16)
        b.extend(1u32.to_le_bytes()); // one name
        b.extend(2u32.to_le_bytes()); // "a\0"
        b.extend(b"a\0");
        b.extend([0u8; 2]); // pad: relative 26 → 28
        b.extend(1u32.to_le_bytes()); // one position, relative 28..32: already 8-aligned after
        b.extend(1.5f64.to_le_bytes());
        b.extend(0u32.to_le_bytes()); // velocity: none
        b.extend(0u32.to_le_bytes()); // effort: none
        let m = decode_joint_state_as(Encoding::Cdr, &b, "t").expect("decodes");
        assert_eq!(m.stamp_ns(), 5_000_000_007);
        assert_eq!(m.name, vec!["a".to_string()]);
        assert_eq!(m.position, vec![1.5]);
        // Four more bytes are not padding.
        b.extend([0u8; 4]);
        assert!(decode_joint_state_as(Encoding::Cdr, &b, "t").is_err());
    }
}
