//! The paper's event segmentation (Sec. III-B): per-frame room probabilities -> event clips.
//!
//! 1. Each frame gets the label `argmax_k P(k|v)` (ties: the lowest label index).
//! 2. Frames whose label is in the irrelevant set (outdoor, ...) are dropped.
//! 3. Adjacent remaining frames with the same label merge into a segment.
//! 4. Each segment's representative is its frame of minimum Shannon entropy
//!    `H = -sum p ln p` (over `p > 0`; ties: the earliest frame).
//! 5. Between two successive representatives (whose labels differ by construction) lies one
//!    event clip, from the source room of the first to the target room of the second.

use crate::error::{KgError, Result};

/// Seconds between frames at the paper's 0.5 FPS sampling.
pub const FRAME_PERIOD_S: f32 = 2.0;

/// A run of frames with one label.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Label index.
    pub label: usize,
    /// First frame (index into the input).
    pub start: usize,
    /// Last frame (inclusive).
    pub end: usize,
    /// Representative (minimum-entropy) frame.
    pub representative: usize,
    /// Its entropy (nats).
    pub entropy: f32,
}

/// One event clip ready to be described.
#[derive(Debug, Clone, PartialEq)]
pub struct Clip {
    /// Start frame (the first representative).
    pub start_frame: usize,
    /// End frame (the second representative).
    pub end_frame: usize,
    /// Source room label index.
    pub source_room: usize,
    /// Target room label index.
    pub target_room: usize,
    /// Start time (s) at 0.5 FPS.
    pub start_s: f32,
    /// End time (s) at 0.5 FPS.
    pub end_s: f32,
}

/// Segments and clips of one video.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Segmentation {
    /// Frame labels after argmax (`None` = dropped as irrelevant).
    pub labels: Vec<Option<usize>>,
    /// Merged segments in time order.
    pub segments: Vec<Segment>,
    /// Event clips in time order (`segments.len() - 1` of them, or none).
    pub clips: Vec<Clip>,
}

/// Shannon entropy (nats) of a probability row.
pub fn entropy(p: &[f32]) -> f32 {
    -p.iter()
        .filter(|&&x| x > 0.0)
        .map(|&x| x * x.ln())
        .sum::<f32>()
}

/// Segments a video given `probs[frame][label]` and the set of irrelevant label indices.
///
/// Errors on an empty label set, rows of unequal length, or negative / non-finite
/// probabilities (naming the frame).
pub fn segment<R: AsRef<[f32]>>(probs: &[R], irrelevant: &[usize]) -> Result<Segmentation> {
    let k = match probs.first() {
        None => return Ok(Segmentation::default()),
        Some(r) => r.as_ref().len(),
    };
    if k == 0 {
        return Err(KgError::Segmentation {
            frame: 0,
            reason: "no room labels (row of length 0)".into(),
        });
    }
    let mut labels = Vec::with_capacity(probs.len());
    for (f, row) in probs.iter().enumerate() {
        let row = row.as_ref();
        if row.len() != k {
            return Err(KgError::Segmentation {
                frame: f,
                reason: format!("{} probabilities, frame 0 has {k}", row.len()),
            });
        }
        if let Some(j) = row.iter().position(|x| !x.is_finite() || *x < 0.0) {
            return Err(KgError::Segmentation {
                frame: f,
                reason: format!(
                    "probability {} at label {j} is negative or not finite",
                    row[j]
                ),
            });
        }
        let mut best = 0;
        for j in 1..k {
            if row[j] > row[best] {
                best = j;
            }
        }
        labels.push((!irrelevant.contains(&best)).then_some(best));
    }
    let mut segments: Vec<Segment> = Vec::new();
    for (f, l) in labels.iter().enumerate() {
        let Some(l) = *l else { continue };
        let h = entropy(probs[f].as_ref());
        match segments.last_mut() {
            Some(s) if s.label == l => {
                s.end = f;
                if h < s.entropy {
                    s.entropy = h;
                    s.representative = f;
                }
            }
            _ => segments.push(Segment {
                label: l,
                start: f,
                end: f,
                representative: f,
                entropy: h,
            }),
        }
    }
    let clips = segments
        .windows(2)
        .map(|w| Clip {
            start_frame: w[0].representative,
            end_frame: w[1].representative,
            source_room: w[0].label,
            target_room: w[1].label,
            start_s: w[0].representative as f32 * FRAME_PERIOD_S,
            end_s: w[1].representative as f32 * FRAME_PERIOD_S,
        })
        .collect();
    Ok(Segmentation {
        labels,
        segments,
        clips,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const IRR: &[usize] = &[3]; // label 3 = outdoor

    #[test]
    fn ties_take_lowest_label_and_earliest_min_entropy_frame() {
        // frame 0: tie between 0 and 1 -> label 0. frames 0,1 same entropy -> rep 0.
        let p = [
            [0.4, 0.4, 0.2, 0.0],
            [0.4, 0.2, 0.4, 0.0],
            [0.1, 0.8, 0.1, 0.0],
        ];
        let s = segment(&p, IRR).unwrap();
        assert_eq!(s.labels, vec![Some(0), Some(0), Some(1)]);
        assert_eq!(s.segments.len(), 2);
        assert_eq!(s.segments[0].representative, 0);
        assert_eq!(s.clips.len(), 1);
        assert_eq!((s.clips[0].start_frame, s.clips[0].end_frame), (0, 2));
        assert_eq!((s.clips[0].source_room, s.clips[0].target_room), (0, 1));
        assert_eq!((s.clips[0].start_s, s.clips[0].end_s), (0.0, 4.0));
    }

    #[test]
    fn representative_is_minimum_entropy() {
        let p = [
            [0.5, 0.3, 0.2, 0.0],
            [0.9, 0.05, 0.05, 0.0], // most certain
            [0.6, 0.2, 0.2, 0.0],
            [0.1, 0.1, 0.8, 0.0],
            [0.0, 0.0, 1.0, 0.0], // entropy 0
        ];
        let s = segment(&p, IRR).unwrap();
        assert_eq!(s.segments[0].representative, 1);
        assert_eq!(s.segments[1].representative, 4);
        assert_eq!(s.segments[1].entropy, 0.0);
        assert_eq!((s.clips[0].start_frame, s.clips[0].end_frame), (1, 4));
    }

    #[test]
    fn one_frame_segments() {
        let p = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [1.0, 0.0, 0.0, 0.0],
        ];
        let s = segment(&p, IRR).unwrap();
        assert_eq!(s.segments.len(), 4);
        let rooms: Vec<(usize, usize)> = s
            .clips
            .iter()
            .map(|c| (c.source_room, c.target_room))
            .collect();
        assert_eq!(rooms, vec![(0, 1), (1, 2), (2, 0)]);
        let frames: Vec<(usize, usize)> = s
            .clips
            .iter()
            .map(|c| (c.start_frame, c.end_frame))
            .collect();
        assert_eq!(frames, vec![(0, 1), (1, 2), (2, 3)]);
    }

    #[test]
    fn no_transition_gives_no_clip() {
        let p = [
            [0.7, 0.2, 0.1, 0.0],
            [0.8, 0.1, 0.1, 0.0],
            [0.6, 0.3, 0.1, 0.0],
        ];
        let s = segment(&p, IRR).unwrap();
        assert_eq!(s.segments.len(), 1);
        assert_eq!(s.segments[0].representative, 1);
        assert!(s.clips.is_empty());
    }

    #[test]
    fn everything_irrelevant_gives_nothing() {
        let p = [[0.1, 0.1, 0.1, 0.7], [0.0, 0.0, 0.0, 1.0]];
        let s = segment(&p, IRR).unwrap();
        assert_eq!(s.labels, vec![None, None]);
        assert!(s.segments.is_empty() && s.clips.is_empty());
    }

    #[test]
    fn irrelevant_frames_are_dropped_before_merging() {
        // kitchen, outdoor, kitchen -> one kitchen segment; then bedroom
        let p = [
            [0.9, 0.1, 0.0, 0.0],
            [0.1, 0.0, 0.0, 0.9],
            [0.95, 0.05, 0.0, 0.0],
            [0.0, 0.2, 0.8, 0.0],
        ];
        let s = segment(&p, IRR).unwrap();
        assert_eq!(s.segments.len(), 2);
        assert_eq!((s.segments[0].start, s.segments[0].end), (0, 2));
        assert_eq!(s.segments[0].representative, 2);
        assert_eq!(s.clips.len(), 1);
        assert_eq!((s.clips[0].source_room, s.clips[0].target_room), (0, 2));
    }

    #[test]
    fn empty_input_and_bad_rows() {
        let empty: [[f32; 2]; 0] = [];
        assert_eq!(segment(&empty, &[]).unwrap(), Segmentation::default());
        let ragged: Vec<Vec<f32>> = vec![vec![0.5, 0.5], vec![1.0]];
        let e = segment(&ragged, &[]).unwrap_err().to_string();
        assert!(e.contains("frame 1"), "{e}");
        let nan = [[0.5, f32::NAN]];
        assert!(
            segment(&nan, &[])
                .unwrap_err()
                .to_string()
                .contains("not finite")
        );
        let none: Vec<Vec<f32>> = vec![vec![]];
        assert!(segment(&none, &[]).is_err());
    }
}
