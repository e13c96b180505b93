"""The STE-VLN policy reference (PyTorch): ASTFF (paper Sec. IV-B) + a cross-modal block + a scoring head.

Every tensor the runtime feeds is named in crates/policy/CONTRACT.md; this module is the reference that
defines what those inputs mean. Attention is written out (matmul + softmax) rather than with
nn.MultiheadAttention so that the exported graph keeps every sequence length dynamic and loads in tract.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn

# Added to the attention logits of masked keys. Finite (not -inf) so that a softmax row stays defined;
# every attention below has at least one key that is never masked.
NEG = -1.0e9
# Score written for a masked (absent) candidate.
MASKED_SCORE = -1.0e9


@dataclass
class PolicyConfig:
    """Dimensions of the policy. The paper's ASTFF configuration is d_model=768, heads=8."""

    d_text: int = 384  # all-MiniLM-L6-v2 token embeddings (last_hidden_state)
    d_view: int = 384  # view encoder feature (the KG's video_encoder dimension)
    d_model: int = 128  # hidden size d (768 in the paper; smaller for the robot's CPU)
    heads: int = 8  # H
    ffn_mult: int = 2  # feed-forward hidden = ffn_mult * d (2 reproduces the paper's 4.73 M at d=768)

    def to_dict(self) -> dict:
        return asdict(self)


class MultiHeadAttention(nn.Module):
    """Scaled dot-product multi-head attention with a key mask (1 = attend, 0 = ignore)."""

    def __init__(self, d: int, heads: int):
        super().__init__()
        if d % heads:
            raise ValueError(f"d_model {d} is not a multiple of heads {heads}")
        self.h = heads
        self.dk = d // heads
        self.w_q = nn.Linear(d, d)
        self.w_k = nn.Linear(d, d)
        self.w_v = nn.Linear(d, d)
        self.w_o = nn.Linear(d, d)

    def forward(self, q: torch.Tensor, kv: torch.Tensor, key_mask: torch.Tensor) -> torch.Tensor:
        b, lq, d = q.shape
        lk = kv.shape[1]
        qh = self.w_q(q).reshape(b, lq, self.h, self.dk).transpose(1, 2)  # [B,H,Lq,dk]
        kh = self.w_k(kv).reshape(b, lk, self.h, self.dk).transpose(1, 2)
        vh = self.w_v(kv).reshape(b, lk, self.h, self.dk).transpose(1, 2)
        logits = torch.matmul(qh, kh.transpose(2, 3)) * (1.0 / math.sqrt(self.dk))
        bias = (1.0 - key_mask)[:, None, None, :] * NEG  # [B,1,1,Lk]
        att = torch.softmax(logits + bias, dim=-1)
        out = torch.matmul(att, vh).transpose(1, 2).reshape(b, lq, d)  # Concat_h Head_h
        return self.w_o(out)


class FeedForward(nn.Module):
    def __init__(self, d: int, hidden: int):
        super().__init__()
        self.fc1 = nn.Linear(d, hidden)
        self.fc2 = nn.Linear(hidden, d)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(torch.nn.functional.gelu(self.fc1(x)))


class Astff(nn.Module):
    """Adaptive SpatioTemporal Feature Fusion as one Knowledge-Guided Transformer block (Sec. IV-B).

    f_t^v' = LayerNorm(f_t^v + Concat_h(Head_h) W_O), Head_h = Attn(f_t^v W_Q^h, F_n W_K^h, F_n W_V^h),
    then the block's feed-forward sublayer with its own residual + LayerNorm.

    The observation (panorama view tokens) is the query; the retrieved video features are keys and values.
    Learnable modality type embeddings (observation, video) are added to each modality's tokens, and the
    video type token itself is prepended to the key/value sequence, so that with n = 0 retrieved features
    (knowledge off: every know_mask entry 0) the attention still has one key and returns a learned default.
    """

    def __init__(self, d: int, heads: int, ffn_mult: int):
        super().__init__()
        self.type_obs = nn.Parameter(torch.zeros(d))
        self.type_video = nn.Parameter(torch.zeros(d))
        self.attn = MultiHeadAttention(d, heads)
        self.ln1 = nn.LayerNorm(d)
        self.ffn = FeedForward(d, ffn_mult * d) if ffn_mult > 0 else None
        self.ln2 = nn.LayerNorm(d) if ffn_mult > 0 else None
        nn.init.normal_(self.type_obs, std=0.02)
        nn.init.normal_(self.type_video, std=0.02)

    def forward(self, obs: torch.Tensor, video: torch.Tensor, video_mask: torch.Tensor) -> torch.Tensor:
        b = obs.shape[0]
        q = obs + self.type_obs
        tok = self.type_video.reshape(1, 1, -1).expand(b, 1, -1)
        mem = torch.cat([tok, video + self.type_video], dim=1)  # [B, 1+N, d]
        mem_mask = torch.cat([torch.ones_like(video_mask[:, :1]), video_mask], dim=1)
        x = self.ln1(q + self.attn(q, mem, mem_mask))
        if self.ffn is not None:
            x = self.ln2(x + self.ffn(x))
        return x


class CrossModalBlock(nn.Module):
    """Queries (candidates, STOP, views) attend to the instruction tokens, then to each other."""

    def __init__(self, d: int, heads: int, ffn_mult: int):
        super().__init__()
        self.cross = MultiHeadAttention(d, heads)
        self.ln1 = nn.LayerNorm(d)
        self.self_attn = MultiHeadAttention(d, heads)
        self.ln2 = nn.LayerNorm(d)
        self.ffn = FeedForward(d, max(ffn_mult, 1) * d)
        self.ln3 = nn.LayerNorm(d)

    def forward(self, x, x_mask, text, text_mask):
        x = self.ln1(x + self.cross(x, text, text_mask))
        x = self.ln2(x + self.self_attn(x, x, x_mask))
        return self.ln3(x + self.ffn(x))


class StePolicy(nn.Module):
    """One decision: (I'_t, panorama, F_n, candidates) -> one score per candidate, then STOP (last)."""

    def __init__(self, cfg: PolicyConfig):
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.text_proj = nn.Linear(cfg.d_text, d)
        self.text_ln = nn.LayerNorm(d)
        # One projection for views and retrieved video features: they come from the same encoder.
        self.view_proj = nn.Linear(cfg.d_view, d)
        self.view_ln = nn.LayerNorm(d)
        self.heading = nn.Linear(2, d)
        self.astff = Astff(d, cfg.heads, cfg.ffn_mult)
        self.cand_geom = nn.Linear(3, d)
        # Sharpness of "the view a candidate was seen in": softmax over views of kappa * cos(heading gap).
        self.log_kappa = nn.Parameter(torch.tensor(math.log(4.0)))
        self.stop = nn.Parameter(torch.zeros(d))
        nn.init.normal_(self.stop, std=0.02)
        self.cross = CrossModalBlock(d, cfg.heads, cfg.ffn_mult)
        self.head = nn.Sequential(nn.Linear(d, d), nn.GELU(), nn.Linear(d, 1))

    def forward(
        self,
        instr_emb,  # [B, L, d_text]
        instr_mask,  # [B, L]
        view_feats,  # [B, V, d_view]
        view_headings,  # [B, V, 2] (sin, cos)
        know_feats,  # [B, N, d_view]
        know_mask,  # [B, N]
        cand_headings,  # [B, C, 2] (sin, cos)
        cand_dist,  # [B, C]
        cand_mask,  # [B, C]
    ):
        text = self.text_ln(self.text_proj(instr_emb))
        obs = self.view_ln(self.view_proj(view_feats)) + self.heading(view_headings)
        know = self.view_ln(self.view_proj(know_feats))
        fused = self.astff(obs, know, know_mask)  # f_t^v'  [B, V, d]

        # Candidate token: its geometry plus the fused view(s) it was seen in.
        cos_gap = torch.matmul(cand_headings, view_headings.transpose(1, 2))  # [B, C, V]
        w = torch.softmax(torch.exp(self.log_kappa) * cos_gap, dim=-1)
        geom = torch.cat([cand_headings, cand_dist.unsqueeze(-1)], dim=-1)
        cand = self.cand_geom(geom) + torch.matmul(w, fused)  # [B, C, d]
        stop = self.stop.reshape(1, 1, -1) + fused.mean(dim=1, keepdim=True)  # [B, 1, d]

        x = torch.cat([cand, stop, fused], dim=1)
        ones = torch.ones_like(fused[:, :, 0])
        x_mask = torch.cat([cand_mask, ones[:, :1], ones], dim=1)
        x = self.cross(x, x_mask, text, instr_mask)

        c = cand.shape[1]
        s = self.head(x[:, : c + 1]).squeeze(-1)  # [B, C+1]
        valid = torch.cat([cand_mask, ones[:, :1]], dim=1)
        return torch.where(valid > 0.5, s, torch.full_like(s, MASKED_SCORE))


INPUT_NAMES = [
    "instr_emb",
    "instr_mask",
    "view_feats",
    "view_headings",
    "know_feats",
    "know_mask",
    "cand_headings",
    "cand_dist",
    "cand_mask",
]
OUTPUT_NAMES = ["scores"]


def count_params(m: nn.Module) -> int:
    return sum(p.numel() for p in m.parameters())


def astff_param_count(d: int, heads: int, ffn_mult: int) -> int:
    return count_params(Astff(d, heads, ffn_mult))
