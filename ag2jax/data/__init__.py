"""Training data for the encoder: demo-video synthesis, video readers, human masks, agent removal, clip datasets."""
