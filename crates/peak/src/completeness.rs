//! Whether an image file holds all of its data. Decoders are lenient about a file that ends
//! early: a JPEG cut short decodes with its missing blocks filled in, and a PNG read only as far
//! as the rows needed never reaches its end. Each check here walks the file's own structure
//! (markers, chunks, the header's pixel-data extent) without decoding it.

use std::io::{self, Read, Seek, SeekFrom};

/// The image file formats recognised by their first bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Format {
    Png,
    Bmp,
    Jpeg,
    Tiff,
    Exr,
}

impl Format {
    /// The format whose signature `head` (the file's first bytes, up to 8) starts with.
    pub(crate) fn from_magic(head: &[u8]) -> Option<Self> {
        if head.starts_with(b"\x89PNG\r\n\x1a\n") {
            Some(Self::Png)
        } else if head.starts_with(b"BM") {
            Some(Self::Bmp)
        } else if head.starts_with(&[0xFF, 0xD8, 0xFF]) {
            Some(Self::Jpeg)
        } else if head.starts_with(b"II*\0") || head.starts_with(b"MM\0*") {
            Some(Self::Tiff)
        } else if head.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
            Some(Self::Exr)
        } else {
            None
        }
    }
}

/// Checks that the PNG, JPEG, BMP or TIFF file read by `reader` is complete: a JPEG's markers
/// lead to its end-of-image marker `FFD9` (anything after it is allowed), a PNG's chunks lead
/// to an `IEND` chunk, a BMP's and a TIFF's pixel data lie within the file. Other formats, and
/// structures the check does not follow (left to the decoder to judge), pass.
///
/// `Ok(Some(message))` for a truncated file, the message starting with "file is truncated";
/// `Ok(None)` otherwise.
///
/// # Errors
/// An I/O error of `reader` other than running out of data.
pub fn image_truncation<R: Read + Seek>(reader: &mut R) -> io::Result<Option<String>> {
    let len = reader.seek(SeekFrom::End(0))?;
    reader.seek(SeekFrom::Start(0))?;
    let mut head = [0u8; 8];
    let got = read_up_to(reader, &mut head)?;
    let detail = match Format::from_magic(&head[..got]) {
        Some(Format::Jpeg) => {
            let mut bytes = Vec::new();
            reader.seek(SeekFrom::Start(0))?;
            reader.read_to_end(&mut bytes)?;
            jpeg_truncation(&bytes)
        }
        Some(Format::Png) => png_truncation(reader, len)?,
        Some(Format::Bmp) => bmp_truncation(reader, len)?,
        Some(Format::Tiff) => tiff_truncation(reader, len, head[0] == b'I')?,
        Some(Format::Exr) | None => None,
    };
    Ok(detail.map(|d| format!("file is truncated: {d}")))
}

/// Reads into `buf` until it is full or the data end: the number of bytes read.
fn read_up_to<R: Read>(reader: &mut R, buf: &mut [u8]) -> io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match reader.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// Walks a JPEG's markers from SOI: segments by their lengths, entropy-coded data up to the
/// next marker that is neither a stuffed `FF00` nor a restart marker. An embedded thumbnail's
/// own EOI lies inside a segment and is skipped with it.
fn jpeg_truncation(b: &[u8]) -> Option<String> {
    let ends = |at: usize| {
        Some(format!(
            "the JPEG's {} bytes end at byte {at}, before its end-of-image marker (FFD9)",
            b.len()
        ))
    };
    let mut pos = 2;
    loop {
        if pos >= b.len() {
            return ends(b.len());
        }
        if b[pos] != 0xFF {
            return None; // Not a marker: the decoder judges the corruption.
        }
        while pos < b.len() && b[pos] == 0xFF {
            pos += 1; // Fill bytes before a marker.
        }
        let Some(&marker) = b.get(pos) else {
            return ends(b.len());
        };
        pos += 1;
        match marker {
            0xD9 | 0x00 => return None, // The end; or not a marker, for the decoder to judge.
            0x01 | 0xD0..=0xD7 => continue,
            _ => {}
        }
        let Some(length) = b.get(pos..pos + 2) else {
            return ends(b.len());
        };
        let length = usize::from(u16::from_be_bytes([length[0], length[1]]));
        if length < 2 {
            return None;
        }
        pos += length;
        if marker == 0xDA {
            // Entropy-coded data follow the scan header up to the next real marker.
            loop {
                match b.get(pos..pos + 2) {
                    None => return ends(b.len()),
                    Some([0xFF, next]) if *next != 0x00 && !(0xD0..=0xD7).contains(next) => break,
                    Some(_) => pos += 1,
                }
            }
        }
    }
}

/// Walks a PNG's chunks (length, type, data, CRC) from the signature to `IEND`.
fn png_truncation<R: Read + Seek>(reader: &mut R, len: u64) -> io::Result<Option<String>> {
    let mut pos = 8u64;
    loop {
        reader.seek(SeekFrom::Start(pos))?;
        let mut header = [0u8; 8];
        if read_up_to(reader, &mut header)? < header.len() {
            return Ok(Some(format!(
                "the PNG's {len} bytes end at byte {pos}, inside a chunk header, before its IEND chunk"
            )));
        }
        let length = u32::from_be_bytes([header[0], header[1], header[2], header[3]]);
        if length > 0x7FFF_FFFF {
            return Ok(None); // Not a valid chunk length: the decoder judges.
        }
        let name = String::from_utf8_lossy(&header[4..]).into_owned();
        let end = pos + 12 + u64::from(length);
        if end > len {
            return Ok(Some(format!(
                "the PNG's {len} bytes end inside its {name} chunk at byte {pos} ({length} data bytes), before its IEND chunk"
            )));
        }
        if &header[4..] == b"IEND" {
            return Ok(None);
        }
        pos = end;
    }
}

fn le_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// A BMP's pixel data (offset from the file header plus the rows the info header describes, or
/// its stated image size when compressed) must lie within the file.
fn bmp_truncation<R: Read + Seek>(reader: &mut R, len: u64) -> io::Result<Option<String>> {
    let mut header = [0u8; 54];
    reader.seek(SeekFrom::Start(0))?;
    let got = read_up_to(reader, &mut header)?;
    let short = |needed: u64| {
        Some(format!(
            "the BMP has {len} bytes, its headers and pixel data need {needed}"
        ))
    };
    if got < 18 {
        return Ok(short(18));
    }
    let dib_size = u64::from(le_u32(&header, 14));
    if dib_size < 40 {
        return Ok(None); // An OS/2 core header: the decoder judges.
    }
    if (got as u64) < 14 + 40 {
        return Ok(short(14 + dib_size));
    }
    let data_offset = u64::from(le_u32(&header, 10));
    let width = u64::from((le_u32(&header, 18) as i32).unsigned_abs());
    let height = u64::from((le_u32(&header, 22) as i32).unsigned_abs());
    let bpp = u64::from(u16::from_le_bytes([header[28], header[29]]));
    let compression = le_u32(&header, 30);
    let image_size = u64::from(le_u32(&header, 34));
    // BI_RGB and BI_BITFIELDS rows are 4-byte aligned; compressed data state their size.
    let pixel_bytes = if compression == 0 || compression == 3 {
        width
            .checked_mul(bpp)
            .and_then(|bits| bits.div_ceil(32).checked_mul(4))
            .and_then(|stride| stride.checked_mul(height))
    } else {
        Some(image_size)
    };
    let needed = pixel_bytes.and_then(|p| p.checked_add(data_offset));
    let needed = needed.map(|n| n.max(14 + dib_size));
    Ok(match needed {
        Some(needed) if needed > len => short(needed),
        _ => None,
    })
}

/// The strips (or tiles) of a TIFF's first image must lie within the file.
fn tiff_truncation<R: Read + Seek>(
    reader: &mut R,
    len: u64,
    little_endian: bool,
) -> io::Result<Option<String>> {
    const STRIP_OFFSETS: u16 = 273;
    const STRIP_BYTE_COUNTS: u16 = 279;
    const TILE_OFFSETS: u16 = 324;
    const TILE_BYTE_COUNTS: u16 = 325;
    /// More parts than any image of the accepted size has: a corrupt count, left to the decoder.
    const MAX_PARTS: u64 = 1 << 20;
    let u16_at = |b: &[u8]| {
        let pair = [b[0], b[1]];
        if little_endian {
            u16::from_le_bytes(pair)
        } else {
            u16::from_be_bytes(pair)
        }
    };
    let u32_at = |b: &[u8]| {
        let quad = [b[0], b[1], b[2], b[3]];
        if little_endian {
            u32::from_le_bytes(quad)
        } else {
            u32::from_be_bytes(quad)
        }
    };
    let ends_in_directory = || {
        Some(format!(
            "the TIFF's {len} bytes end inside its image directory"
        ))
    };
    let mut header = [0u8; 8];
    reader.seek(SeekFrom::Start(0))?;
    if read_up_to(reader, &mut header)? < header.len() {
        return Ok(ends_in_directory());
    }
    let directory = u64::from(u32_at(&header[4..]));
    reader.seek(SeekFrom::Start(directory))?;
    let mut count = [0u8; 2];
    if directory + 2 > len || read_up_to(reader, &mut count)? < 2 {
        return Ok(ends_in_directory());
    }
    let entries = usize::from(u16_at(&count));
    let mut table = vec![0u8; 12 * entries];
    if read_up_to(reader, &mut table)? < table.len() {
        return Ok(ends_in_directory());
    }
    // (tag, values) of the four tags that locate the pixel data.
    let mut found: Vec<(u16, Vec<u64>)> = Vec::new();
    for entry in table.chunks_exact(12) {
        let tag = u16_at(entry);
        if ![
            STRIP_OFFSETS,
            STRIP_BYTE_COUNTS,
            TILE_OFFSETS,
            TILE_BYTE_COUNTS,
        ]
        .contains(&tag)
        {
            continue;
        }
        let size = match u16_at(&entry[2..]) {
            3 => 2u64,
            4 => 4,
            _ => return Ok(None),
        };
        let n = u64::from(u32_at(&entry[4..]));
        if n > MAX_PARTS {
            return Ok(None);
        }
        let mut raw = vec![0u8; (n * size) as usize];
        if n * size <= 4 {
            let inline = raw.len();
            raw.copy_from_slice(&entry[8..8 + inline]);
        } else {
            let at = u64::from(u32_at(&entry[8..]));
            if at + n * size > len {
                return Ok(ends_in_directory());
            }
            reader.seek(SeekFrom::Start(at))?;
            if read_up_to(reader, &mut raw)? < raw.len() {
                return Ok(ends_in_directory());
            }
        }
        let values = raw
            .chunks_exact(size as usize)
            .map(|v| {
                if size == 2 {
                    u64::from(u16_at(v))
                } else {
                    u64::from(u32_at(v))
                }
            })
            .collect();
        found.push((tag, values));
    }
    let values = |tag: u16| found.iter().find(|(t, _)| *t == tag).map(|(_, v)| v);
    for (offsets, counts, part) in [
        (STRIP_OFFSETS, STRIP_BYTE_COUNTS, "strip"),
        (TILE_OFFSETS, TILE_BYTE_COUNTS, "tile"),
    ] {
        let (Some(offsets), Some(counts)) = (values(offsets), values(counts)) else {
            continue;
        };
        for (i, (&at, &n)) in offsets.iter().zip(counts).enumerate() {
            if at + n > len {
                return Ok(Some(format!(
                    "the TIFF's {len} bytes end before its {part} {i} (bytes {at}..{})",
                    at + n
                )));
            }
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn check(bytes: &[u8]) -> Option<String> {
        image_truncation(&mut Cursor::new(bytes)).unwrap()
    }

    #[test]
    fn a_jpeg_needs_its_end_marker_and_may_carry_padding() {
        // SOI, a COM segment holding an FFD9 (skipped with its segment), SOS, data, EOI.
        let mut jpeg = vec![0xFF, 0xD8, 0xFF, 0xFE, 0x00, 0x04, 0xFF, 0xD9];
        jpeg.extend([
            0xFF, 0xDA, 0x00, 0x02, 0x12, 0xFF, 0x00, 0x34, 0xFF, 0xD0, 0x56,
        ]);
        jpeg.extend([0xFF, 0xD9]);
        assert_eq!(check(&jpeg), None);
        let mut padded = jpeg.clone();
        padded.extend([0u8; 16]);
        assert_eq!(check(&padded), None);
        for cut in 3..jpeg.len() {
            let message = check(&jpeg[..cut]).unwrap_or_else(|| panic!("cut at {cut}"));
            assert!(message.contains("end-of-image marker"), "{message}");
        }
    }

    #[test]
    fn a_png_needs_its_iend_chunk() {
        let chunk = |name: &[u8; 4], data: &[u8]| {
            let mut c = (data.len() as u32).to_be_bytes().to_vec();
            c.extend(name);
            c.extend(data);
            c.extend([0u8; 4]);
            c
        };
        let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
        png.extend(chunk(b"IHDR", &[0; 13]));
        png.extend(chunk(b"IDAT", &[7; 40]));
        png.extend(chunk(b"IEND", &[]));
        assert_eq!(check(&png), None);
        for cut in 8..png.len() {
            let message = check(&png[..cut]).unwrap_or_else(|| panic!("cut at {cut}"));
            assert!(message.contains("before its IEND chunk"), "{message}");
        }
    }

    #[test]
    fn other_bytes_pass_to_the_decoder() {
        assert_eq!(check(b""), None);
        assert_eq!(check(b"not an image at all"), None);
        assert_eq!(check(&[0xFF, 0xD8, 0xFF, 0x00, 0x12]), None);
    }
}
