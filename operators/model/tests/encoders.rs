//! The frozen encoders: the real EfficientNet-Lite0 and MiniLM weights that
//! `scripts/setup.sh` installs into `models/`, and the CLIP text loader against a
//! small generated checkpoint under the public tensor names.

use std::path::PathBuf;

use candle_core::{DType, Device, IndexOp, Tensor};
use candle_nn::{VarBuilder, VarMap};
use candle_transformers::models::clip::text_model::{Activation, ClipTextConfig};
use foresight_model::efficientnet::{self, EfficientNetLite0};
use foresight_model::language::{ClipText, MiniLm};
use foresight_model::testing::{assert_close, max_abs_diff};

fn models() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

fn cosine(a: &Tensor, b: &Tensor) -> f32 {
    // Both are L2-normalised.
    (a * b)
        .unwrap()
        .sum_all()
        .unwrap()
        .to_scalar::<f32>()
        .unwrap()
}

#[test]
fn efficientnet_lite0_reads_the_package_weights_and_sees_images_apart() {
    let dev = Device::Cpu;
    let path = models().join("efficientnet-lite0.safetensors");
    let net = EfficientNetLite0::load(&path, &dev).expect("run `bash scripts/setup.sh` first");
    // A bright square on a dark background, and the same square moved.
    let mut a = vec![20u8; 96 * 96 * 3];
    let mut b = a.clone();
    for y in 20..50 {
        for x in 20..50 {
            a[(y * 96 + x) * 3] = 230;
            b[((y + 30) * 96 + x + 30) * 3 + 1] = 230;
        }
    }
    let rgb = Tensor::from_vec([a, b].concat(), (2, 96, 96, 3), &dev).unwrap();
    let tokens = net
        .forward(&EfficientNetLite0::preprocess(&rgb).unwrap())
        .unwrap();
    assert_eq!(
        tokens.dims(),
        &[2, efficientnet::tokens(96), efficientnet::WIDTH]
    );
    assert_eq!(efficientnet::tokens(96), 10);
    let v = tokens.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    assert!(v.iter().all(|x| x.is_finite()));
    // ReLU6 and a linear projection: not all zero, and the two images differ.
    assert!(v.iter().any(|x| x.abs() > 0.1));
    assert!(max_abs_diff(&tokens.i(0).unwrap(), &tokens.i(1).unwrap()) > 0.1);
    // The first token is the mean of the cells.
    let mean = tokens.i((.., 1..)).unwrap().mean(1).unwrap();
    assert_close("mean token", &mean, &tokens.i((.., 0)).unwrap(), 1e-5);
    // A missing file says how to get it.
    let err = EfficientNetLite0::load(&models().join("nope.safetensors"), &dev)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("scripts/setup.sh"), "{err}");
}

#[test]
fn minilm_embeds_paraphrases_closer_than_other_tasks() {
    let dev = Device::Cpu;
    let m = MiniLm::load(&models().join("all-MiniLM-L6-v2"), &dev)
        .expect("run `bash scripts/setup.sh` first");
    let pick = m
        .embed("pick up the puck and place it at the goal")
        .unwrap();
    let para = m.embed("grasp the puck and put it on the target").unwrap();
    let drawer = m.embed("open the drawer").unwrap();
    assert_eq!(pick.dims(), &[384]);
    assert!((cosine(&pick, &pick) - 1.0).abs() < 1e-4);
    let (near, far) = (cosine(&pick, &para), cosine(&pick, &drawer));
    assert!(near > far + 0.2, "paraphrase {near}, other task {far}");
}

fn tiny_clip() -> ClipTextConfig {
    ClipTextConfig {
        vocab_size: 50,
        embed_dim: 16,
        activation: Activation::QuickGelu,
        intermediate_size: 32,
        max_position_embeddings: 8,
        pad_with: None,
        num_hidden_layers: 2,
        num_attention_heads: 2,
        projection_dim: 12,
    }
}

#[test]
fn the_clip_text_loader_reads_a_checkpoint_with_the_public_names() {
    let dev = Device::Cpu;
    let cfg = tiny_clip();
    let varmap = VarMap::new();
    let clip = ClipText::new(&cfg, VarBuilder::from_varmap(&varmap, DType::F32, &dev)).unwrap();
    let names: Vec<String> = varmap.data().lock().unwrap().keys().cloned().collect();
    // The names of openai/clip-vit-base-patch32's text tower.
    for public in [
        "text_model.embeddings.token_embedding.weight",
        "text_model.embeddings.position_embedding.weight",
        "text_model.encoder.layers.0.self_attn.q_proj.weight",
        "text_model.encoder.layers.1.mlp.fc2.bias",
        "text_model.encoder.layers.0.layer_norm1.weight",
        "text_model.final_layer_norm.bias",
        "text_projection.weight",
    ] {
        assert!(
            names.iter().any(|n| n == public),
            "{public} not in {names:?}"
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.safetensors");
    varmap.save(&path).unwrap();
    // SAFETY: a temp file this test wrote and does not change.
    let vb = unsafe { VarBuilder::from_mmaped_safetensors(&[&path], DType::F32, &dev).unwrap() };
    let loaded = ClipText::new(&cfg, vb).unwrap();
    let ids = [3u32, 7, 49];
    let a = clip.embed_ids(&ids, &dev).unwrap();
    assert_eq!(a.dims(), &[12]);
    assert_close("reloaded", &a, &loaded.embed_ids(&ids, &dev).unwrap(), 1e-6);
    // The pooled token is the end-of-text one: changing a token after it changes nothing.
    let b = clip.embed_ids(&[3, 49, 7], &dev).unwrap();
    let c = clip.embed_ids(&[3, 49, 8], &dev).unwrap();
    assert_close("after end of text", &b, &c, 1e-6);
    assert!(clip.embed_ids(&[1; 9], &dev).is_err());
}
