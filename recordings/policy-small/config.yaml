history: 4
future_shift: 3
action_chunk: 5
flow_steps: 6
flow_points: 64
flow_queries: 2
image_size: 96
views: 2
vision: efficient-net-lite0
language: mini-lm-l6
resampler:
  depth: 1
  heads: 2
  head_dim: 32
  latents: 4
d_model: 64
layers: 2
heads: 4
mlp: 256
arm_dims: 3
decoder:
  width: 64
  layers: 1
  heads: 4
  patch_size: 16
cvae:
  latent: 8
  width: 64
  blocks: 1
  heads: 4
variant: 3d
pretraining: false
loss:
  alpha: 0.01
  beta: 0.05
  gamma: 0.1
  delta: 0.1
  kl: 1.0
