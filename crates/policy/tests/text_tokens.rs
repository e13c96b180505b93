//! ste-infer's token-level MiniLM output (added for the policy's I'_t): mean-pooling it over the tokens
//! gives exactly the sentence embedding the KG's retrieval uses, and the special tokens reach the encoder
//! as written.

use ste_infer::{TextEncoder, mean_pool_normalize};
use ste_policy::TokenEmbeddings;

fn encoder() -> Option<TextEncoder> {
    match TextEncoder::load(&TextEncoder::default_dir()) {
        Ok(e) => Some(e),
        Err(e) => {
            assert!(
                std::env::var("STE_REQUIRE_ORACLES").as_deref() != Ok("1"),
                "MiniLM absent: {e} (STE_REQUIRE_ORACLES=1, so this fails)"
            );
            println!("SKIP: MiniLM absent ({e}); run scripts/fetch_models.sh");
            None
        }
    }
}

#[test]
fn pooled_token_embeddings_equal_the_sentence_embedding() {
    let Some(enc) = encoder() else { return };
    for text in [
        "I am thirsty, find the water for me",
        "find the sink <EVENT> walk from the corridor through the door into the kitchen <SCENE> the kitchen with the sink",
    ] {
        let t = TokenEmbeddings::encode(&enc, text).unwrap();
        assert_eq!(t.dim, 384);
        assert_eq!(t.len, enc.token_ids(text).unwrap().len());
        assert_eq!(t.data.len(), t.len * 384);
        let pooled = mean_pool_normalize(&t.data, &vec![1; t.len], 384);
        let sentence = enc.encode(text).unwrap();
        let err = pooled
            .iter()
            .zip(&sentence)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        assert!(err < 1e-6, "{text}: {err}");
    }
    // <EVENT> is plain text to WordPiece: '<', 'event', '>' (no added vocabulary).
    let with = enc.token_ids("a <EVENT> b").unwrap();
    let without = enc.token_ids("a b").unwrap();
    assert_eq!(with.len(), without.len() + 3);
    assert!(TokenEmbeddings::encode(&enc, "   ").is_err());
}
