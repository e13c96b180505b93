//! Length checks of record bodies before `mcap::parse_record` sees them.

#[derive(Clone, Copy)]
pub(super) enum Tok {
    Fixed(usize),
    Str,
    Bytes32,
    Bytes64,
}

/// Check that every length prefix of a record body stays inside the body, before handing it
/// to `mcap::parse_record` (mcap 0.26 reserves a declared string length before checking it:
/// found by the `mcap_read` fuzz target as a 4 GB allocation; see FUZZING.md).
pub(crate) fn validate_record(op: u8, body: &[u8]) -> std::result::Result<(), String> {
    use Tok::*;
    let layout: &[Tok] = match op {
        0x01 => &[Str, Str],
        0x02 => &[Fixed(20)],
        0x03 => &[Fixed(2), Str, Str, Bytes32],
        0x04 => &[Fixed(4), Str, Str, Bytes32],
        0x05 => &[Fixed(22)],
        0x06 => &[Fixed(28), Str, Bytes64],
        0x07 => &[Fixed(2), Bytes32],
        0x08 => &[Fixed(32), Bytes32, Fixed(8), Str, Fixed(16)],
        0x09 => &[Fixed(16), Str, Str, Bytes64, Fixed(4)],
        0x0A => &[Fixed(40), Str, Str],
        0x0B => &[Fixed(42), Bytes32],
        0x0C => &[Str, Bytes32],
        0x0D => &[Fixed(16), Str],
        0x0E => &[Fixed(17)],
        0x0F => &[Fixed(4)],
        _ => return Ok(()),
    };
    let mut pos = 0usize;
    let need = |pos: usize, n: u64, what: &str| -> std::result::Result<usize, String> {
        let left = (body.len() - pos) as u64;
        if n > left {
            Err(format!(
                "{what} of {n} bytes at body offset {pos} exceeds the {left} bytes left in the record"
            ))
        } else {
            Ok(pos + n as usize)
        }
    };
    for t in layout {
        pos = match *t {
            Fixed(n) => need(pos, n as u64, "fixed fields")?,
            Str | Bytes32 => {
                let p = need(pos, 4, "length prefix")?;
                let n = u32::from_le_bytes(body[pos..p].try_into().unwrap_or([0; 4]));
                need(
                    p,
                    u64::from(n),
                    if matches!(t, Str) {
                        "string"
                    } else {
                        "byte array"
                    },
                )?
            }
            Bytes64 => {
                let p = need(pos, 8, "length prefix")?;
                let n = u64::from_le_bytes(body[pos..p].try_into().unwrap_or([0; 8]));
                need(p, n, "data")?
            }
        };
    }
    // maps (Channel / Metadata metadata) hold strings inside their byte length
    if matches!(op, 0x04 | 0x0C) {
        let start = match op {
            0x04 => {
                let mut p = 4;
                for _ in 0..2 {
                    let n =
                        u32::from_le_bytes(body[p..p + 4].try_into().unwrap_or([0; 4])) as usize;
                    p += 4 + n;
                }
                p
            }
            _ => 4 + u32::from_le_bytes(body[0..4].try_into().unwrap_or([0; 4])) as usize,
        };
        let len = u32::from_le_bytes(body[start..start + 4].try_into().unwrap_or([0; 4])) as usize;
        let map = &body[start + 4..start + 4 + len];
        let mut q = 0usize;
        let mut strings = 0usize;
        while q < map.len() {
            if map.len() - q < 4 {
                return Err(format!("map entry length cut off at map offset {q}"));
            }
            let n = u32::from_le_bytes(map[q..q + 4].try_into().unwrap_or([0; 4])) as usize;
            if n > map.len() - q - 4 {
                return Err(format!(
                    "map string of {n} bytes at map offset {q} exceeds the map"
                ));
            }
            q += 4 + n;
            strings += 1;
        }
        // a key without its value makes mcap read the value's length from past the map
        // (fuzz finding: a 2.3 GB allocation)
        if strings % 2 == 1 {
            return Err(format!(
                "map ends after a key without its value (map offset {q})"
            ));
        }
    }
    Ok(())
}
