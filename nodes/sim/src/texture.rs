//! Textures: small crops of real photographs (`nodes/sim/textures/`, licences in its README),
//! embedded in the binary as PPM so nothing is read from disk at run time.

/// Texture names, in index order.
pub const NAMES: &[&str] = &[
    "wall_corridor",
    "wall_corridor2",
    "lab_red",
    "lab_red2",
    "desk",
    "desk2",
    "floor",
];

const DATA: &[&[u8]] = &[
    include_bytes!("../textures/wall_corridor.ppm"),
    include_bytes!("../textures/wall_corridor2.ppm"),
    include_bytes!("../textures/lab_red.ppm"),
    include_bytes!("../textures/lab_red2.ppm"),
    include_bytes!("../textures/desk.ppm"),
    include_bytes!("../textures/desk2.ppm"),
    include_bytes!("../textures/floor.ppm"),
];

/// A decoded texture: linear 0..1 RGB, row-major, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// RGB per pixel.
    pub rgb: Vec<[f32; 3]>,
}

impl Texture {
    /// Sample with wrap-around at texture coordinates (u, v) in texels.
    #[inline]
    pub fn sample(&self, u: f64, v: f64) -> [f32; 3] {
        let x = (u.rem_euclid(self.width as f64)) as usize % self.width;
        let y = (v.rem_euclid(self.height as f64)) as usize % self.height;
        self.rgb[y * self.width + x]
    }
}

/// Parse a binary PPM (P6, maxval 255).
pub fn parse_ppm(data: &[u8]) -> Option<Texture> {
    let mut fields = Vec::new();
    let mut i = 0;
    while fields.len() < 4 && i < data.len() {
        while i < data.len() && data[i].is_ascii_whitespace() {
            i += 1;
        }
        let s = i;
        while i < data.len() && !data[i].is_ascii_whitespace() {
            i += 1;
        }
        fields.push(std::str::from_utf8(&data[s..i]).ok()?.to_string());
    }
    i += 1;
    if fields.first().map(String::as_str) != Some("P6") || fields.get(3)?.as_str() != "255" {
        return None;
    }
    let width: usize = fields[1].parse().ok()?;
    let height: usize = fields[2].parse().ok()?;
    let px = data.get(i..i + width * height * 3)?;
    let rgb = px
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]].map(|v| f32::from(v) / 255.0))
        .collect();
    Some(Texture { width, height, rgb })
}

/// All textures, decoded (index = position in [`NAMES`]).
pub fn all() -> Vec<Texture> {
    DATA.iter()
        .map(|d| {
            parse_ppm(d).unwrap_or(Texture {
                width: 1,
                height: 1,
                rgb: vec![[0.5; 3]],
            })
        })
        .collect()
}

/// Index of a texture name.
pub fn try_index_of(name: &str) -> Option<usize> {
    NAMES.iter().position(|n| *n == name)
}

/// Index of a known texture name (0 if unknown).
pub fn index_of(name: &str) -> usize {
    try_index_of(name).unwrap_or(0)
}

/// A texture for an object name, from a hash (photographs of desks and labs, never the floor).
pub fn for_name(name: &str) -> usize {
    let h = name
        .bytes()
        .fold(0u32, |h, b| h.wrapping_mul(31).wrapping_add(u32::from(b)));
    2 + (h as usize % 4)
}

#[cfg(test)]
mod tests {
    #[test]
    fn embedded_textures_decode() {
        let t = super::all();
        assert_eq!(t.len(), super::NAMES.len());
        for x in &t {
            assert!(x.width >= 100 && x.height >= 40);
            // real photographs: not flat
            let mean: f32 = x.rgb.iter().map(|p| p[0]).sum::<f32>() / x.rgb.len() as f32;
            let var: f32 =
                x.rgb.iter().map(|p| (p[0] - mean).powi(2)).sum::<f32>() / x.rgb.len() as f32;
            assert!(var > 1e-3, "variance {var}");
        }
    }
}
