"""Training data for the encoder, along the data flow.

* demo synthesis: :mod:`~ag2jax.data.demo_scenes` (sampled scenes), with
  :mod:`~ag2jax.data.demo_tasks` (out-of-domain tasks and scene samplers),
  :mod:`~ag2jax.data.demo_cameras` (their cameras) and :mod:`~ag2jax.data.demo_vary`
  (in-domain samplers); :mod:`~ag2jax.data.avatar` (the hand),
  :mod:`~ag2jax.data.demo_render` (one clip), :mod:`~ag2jax.data.demos` (the dataset of
  videos + masks);
* reading clips: :mod:`~ag2jax.data.files`, :mod:`~ag2jax.data.decode`,
  :mod:`~ag2jax.data.video_io` (video / frame folders), :mod:`~ag2jax.data.epic`
  (EPIC-KITCHENS), :mod:`~ag2jax.data.readers` (``open_clips``, ``detect_layout``);
* agent removal: :mod:`~ag2jax.data.mask_sources`, :mod:`~ag2jax.data.human_masks`,
  :mod:`~ag2jax.data.agent_removal`, :mod:`~ag2jax.data.dataset_writer`,
  :mod:`~ag2jax.data.preprocess` (the whole step);
* serving clips to pretraining: :mod:`~ag2jax.data.manifest`, :mod:`~ag2jax.data.dataset`
  (PNG dataset), :mod:`~ag2jax.data.clips` (protocol, in-memory clips).
"""
