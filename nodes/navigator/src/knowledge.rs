//! [`KgRetriever`]: coarse-to-fine retrieval on a YE-KG file (`ste-kg`) with the MiniLM text
//! encoder (`ste-infer`), as `kg query` assembles it: prepare → encode → coarse → rank →
//! augment, then per step fine → augment.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ste_kg::{CoarseParams, Kg, Label, Mix, Search, Subgraph};
use ste_msgs::ste_vln_msgs::KnowledgeEvent;

use crate::components::{CoarseOut, FineOut, Retriever};

/// Why the knowledge could not be loaded (the node refuses to start).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum KnowledgeError {
    /// The KG file is missing or invalid.
    #[error("kg_file {path}: {reason}")]
    Kg {
        /// File.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The text encoder could not be loaded.
    #[error("text_encoder_dir {path}: {reason} (run scripts/fetch_models.sh)")]
    Encoder {
        /// Directory.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The KG's text embeddings and the encoder disagree.
    #[error("kg_file {path}: text embeddings have {kg} dims, the text encoder {encoder}")]
    Dims {
        /// File.
        path: PathBuf,
        /// KG text dim.
        kg: usize,
        /// Encoder dim.
        encoder: usize,
    },
}

/// Text encoding: the real MiniLM, or (tests only) anything else of the KG's dimension.
pub trait TextEmbed {
    /// One unit-norm embedding.
    fn embed(&self, text: &str) -> Result<Vec<f32>, String>;
    /// Dimension.
    fn dim(&self) -> usize;
}

impl TextEmbed for ste_infer::TextEncoder {
    fn embed(&self, text: &str) -> Result<Vec<f32>, String> {
        self.encode(text).map_err(|e| e.to_string())
    }
    fn dim(&self) -> usize {
        ste_infer::TextEncoder::dim(self)
    }
}

impl<T: TextEmbed + ?Sized> TextEmbed for std::sync::Arc<T> {
    fn embed(&self, text: &str) -> Result<Vec<f32>, String> {
        (**self).embed(text)
    }
    fn dim(&self) -> usize {
        (**self).dim()
    }
}

/// Retrieval settings (from the parameters).
#[derive(Debug, Clone, Copy)]
pub struct RetrievalParams {
    /// Seeds.
    pub k: usize,
    /// Expansion depth.
    pub max_depth: usize,
    /// Subgraph bound.
    pub max_nodes: usize,
    /// Fine events per step.
    pub n: usize,
    /// The best goal-room seeds that stand for the goal.
    pub goal_seeds: usize,
    /// Augmentation mix.
    pub mix: Mix,
}

/// Coarse-to-fine retrieval over one loaded KG.
pub struct KgRetriever {
    kg: Kg,
    encoder: Box<dyn TextEmbed>,
    p: RetrievalParams,
    sub: Option<Subgraph>,
    instruction: String,
}

/// Loads the KG (checksum and shape checks of `ste-kg`) and pairs it with an encoder.
pub fn open_kg(path: &Path) -> Result<Kg, KnowledgeError> {
    if !path.exists() {
        return Err(KnowledgeError::Kg {
            path: path.into(),
            reason: "no such file".into(),
        });
    }
    Kg::open(path).map_err(|e| KnowledgeError::Kg {
        path: path.into(),
        reason: e.to_string(),
    })
}

/// Loads MiniLM from `dir` (empty: ste-infer's cache).
pub fn open_encoder(dir: &str) -> Result<ste_infer::TextEncoder, KnowledgeError> {
    let d = if dir.is_empty() {
        ste_infer::TextEncoder::default_dir()
    } else {
        PathBuf::from(dir)
    };
    ste_infer::TextEncoder::load(&d).map_err(|e| KnowledgeError::Encoder {
        path: d.clone(),
        reason: e.to_string(),
    })
}

fn event(kg: &Kg, id: u32, score: f32) -> KnowledgeEvent {
    KnowledgeEvent {
        id,
        label: match kg.label(id) {
            Label::Event => KnowledgeEvent::EVENT,
            _ => KnowledgeEvent::SCENE,
        },
        source_room: kg.source_room(id).to_string(),
        action: kg.action(id).to_string(),
        target_room: kg.target_room(id).to_string(),
        text: kg.text(id).to_string(),
        score,
    }
}

impl KgRetriever {
    /// A retriever; `path` is for messages.
    pub fn new(
        path: &Path,
        kg: Kg,
        encoder: Box<dyn TextEmbed>,
        p: RetrievalParams,
    ) -> Result<KgRetriever, KnowledgeError> {
        if kg.text_dim() != encoder.dim() {
            return Err(KnowledgeError::Dims {
                path: path.into(),
                kg: kg.text_dim(),
                encoder: encoder.dim(),
            });
        }
        Ok(KgRetriever {
            kg,
            encoder,
            p,
            sub: None,
            instruction: String::new(),
        })
    }

    /// The loaded graph.
    pub fn kg(&self) -> &Kg {
        &self.kg
    }

    fn video_rows(&self, ids: &[u32]) -> Vec<Vec<f32>> {
        match self.kg.video_features() {
            Ok(f) => ids.iter().map(|&id| f.row(id as usize)).collect(),
            Err(_) => Vec::new(),
        }
    }
}

impl Retriever for KgRetriever {
    fn coarse(&mut self, instruction: &str) -> Result<CoarseOut, String> {
        let text = ste_kg::prepare_instruction(instruction).map_err(|e| e.to_string())?;
        let q = self.encoder.embed(&text)?;
        let cp = CoarseParams {
            k: self.p.k,
            max_depth: self.p.max_depth,
            max_nodes: self.p.max_nodes,
            search: Search::default(),
        };
        let sub = ste_kg::coarse(&self.kg, &q, &cp).map_err(|e| e.to_string())?;
        let ranked = ste_kg::rank_subgraph(&self.kg, &sub, &q).map_err(|e| e.to_string())?;
        let ids: Vec<u32> = ranked.iter().map(|h| h.id).collect();
        let augmented = ste_kg::augment(&text, &self.kg, &ids, self.p.mix);
        let seeds: Vec<KnowledgeEvent> = sub
            .seeds
            .iter()
            .map(|h| event(&self.kg, h.id, h.score))
            .collect();
        // where the seeds lead, weighted by their scores
        let mut w: BTreeMap<String, f32> = BTreeMap::new();
        for s in &seeds {
            *w.entry(s.target_room.clone()).or_default() += s.score.max(0.0);
        }
        let mut rooms: Vec<(String, f32)> = w.into_iter().collect();
        rooms.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        let mut subgraph = sub.nodes.clone();
        subgraph.sort_unstable();
        self.sub = Some(sub);
        self.instruction = text;
        Ok(CoarseOut {
            seeds,
            subgraph,
            augmented,
            goal_rooms: rooms.into_iter().map(|r| r.0).collect(),
        })
    }

    fn fine(&mut self, view: &[f32]) -> Result<FineOut, String> {
        let Some(sub) = &self.sub else {
            return Err("no coarse subgraph".into());
        };
        let r = ste_kg::fine(&self.kg, sub, view, self.p.n).map_err(|e| e.to_string())?;
        let mut ranked: Vec<u32> = r.hits.iter().map(|h| h.id).collect();
        ranked.extend(r.next.iter().copied());
        let augmented = ste_kg::augment(&self.instruction, &self.kg, &ranked, self.p.mix);
        let hit_ids: Vec<u32> = r.hits.iter().map(|h| h.id).collect();
        // what the goal looks like: the best seeds (the events the instruction matched) that lie
        // in the goal room, else every goal-room event of the subgraph; a lower seed of the goal
        // room is often another corner of it (the sink of the pantry for "water")
        let goal_ids = match ste_policy::goal_room(&self.kg, sub) {
            Some(room) => {
                let mut seeds = ste_policy::goal_seeds(&self.kg, sub, room);
                seeds.truncate(self.p.goal_seeds.max(1));
                if seeds.is_empty() {
                    ste_policy::goal_nodes(&self.kg, sub, room)
                } else {
                    seeds
                }
            }
            None => Vec::new(),
        };
        Ok(FineOut {
            hits: r
                .hits
                .iter()
                .map(|h| event(&self.kg, h.id, h.score))
                .collect(),
            next: r
                .next
                .iter()
                .map(|&id| event(&self.kg, id, f32::NAN))
                .collect(),
            tail: r.tail.map(|id| event(&self.kg, id, f32::NAN)),
            augmented,
            hit_features: self.video_rows(&hit_ids),
            next_features: self.video_rows(&r.next),
            goal_features: self.video_rows(&goal_ids),
        })
    }

    fn video_dim(&self) -> usize {
        self.kg.video_dim()
    }

    fn video_encoder(&self) -> String {
        self.kg
            .metadata()
            .get("video_encoder")
            .cloned()
            .unwrap_or_default()
    }
}
