//! The MAE ViT loader reads a generated checkpoint that carries exactly the public
//! MAE tensor names, and names the tensor a damaged one lacks.

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor};
use foresight_model::vit::{Vit, VitConfig};

fn tiny() -> VitConfig {
    VitConfig {
        image_size: 32,
        patch_size: 16,
        width: 16,
        depth: 2,
        heads: 2,
        mlp: 32,
    }
}

/// The public MAE state-dict names and shapes for `c` (timm's ViT layout).
fn public_tensors(c: &VitConfig) -> HashMap<String, Tensor> {
    let dev = Device::Cpu;
    let w = c.width;
    let mut shapes: Vec<(String, Vec<usize>)> = vec![
        ("cls_token".into(), vec![1, 1, w]),
        ("pos_embed".into(), vec![1, c.patches() + 1, w]),
        (
            "patch_embed.proj.weight".into(),
            vec![w, 3, c.patch_size, c.patch_size],
        ),
        ("patch_embed.proj.bias".into(), vec![w]),
        ("norm.weight".into(), vec![w]),
        ("norm.bias".into(), vec![w]),
    ];
    for i in 0..c.depth {
        for (name, shape) in [
            ("norm1.weight", vec![w]),
            ("norm1.bias", vec![w]),
            ("attn.qkv.weight", vec![3 * w, w]),
            ("attn.qkv.bias", vec![3 * w]),
            ("attn.proj.weight", vec![w, w]),
            ("attn.proj.bias", vec![w]),
            ("norm2.weight", vec![w]),
            ("norm2.bias", vec![w]),
            ("mlp.fc1.weight", vec![c.mlp, w]),
            ("mlp.fc1.bias", vec![c.mlp]),
            ("mlp.fc2.weight", vec![w, c.mlp]),
            ("mlp.fc2.bias", vec![w]),
        ] {
            shapes.push((format!("blocks.{i}.{name}"), shape));
        }
    }
    shapes
        .into_iter()
        .map(|(n, s)| (n, (Tensor::randn(0f32, 0.02, s, &dev).unwrap())))
        .collect()
}

#[test]
fn loads_the_public_names_and_encodes_to_cls_plus_patches() {
    let c = tiny();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mae.safetensors");
    candle_core::safetensors::save(&public_tensors(&c), &path).unwrap();
    let vit = Vit::load(c, &path, &Device::Cpu).unwrap();
    let rgb = Tensor::rand(0f32, 255.0, (2, 32, 32, 3), &Device::Cpu)
        .unwrap()
        .to_dtype(DType::U8)
        .unwrap();
    let tokens = vit.forward(&Vit::preprocess(&rgb).unwrap()).unwrap();
    assert_eq!(tokens.dims(), &[2, 1 + c.patches(), c.width]);
    let finite = tokens
        .flatten_all()
        .unwrap()
        .to_vec1::<f32>()
        .unwrap()
        .iter()
        .all(|v| v.is_finite());
    assert!(finite);
    let wrong = Tensor::zeros((1, 3, 48, 48), DType::F32, &Device::Cpu).unwrap();
    assert!(
        vit.forward(&wrong)
            .unwrap_err()
            .to_string()
            .contains("resize")
    );
}

#[test]
fn a_checkpoint_without_a_tensor_names_it() {
    let c = tiny();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.safetensors");
    let mut tensors = public_tensors(&c);
    tensors.remove("blocks.1.attn.qkv.weight");
    candle_core::safetensors::save(&tensors, &path).unwrap();
    let err = Vit::load(c, &path, &Device::Cpu).unwrap_err().to_string();
    assert!(err.contains("blocks.1.attn.qkv.weight"), "{err}");
}

#[test]
fn the_paper_encoder_is_vit_b16() {
    let c = VitConfig::mae_vit_b16();
    assert_eq!((c.width, c.depth, c.heads, c.patches()), (768, 12, 12, 196));
}
