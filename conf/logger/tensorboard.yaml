# TensorBoard scalars in RUN_DIR/tb (tensorboard --logdir outputs): episodes and losses.
backend: tensorboard
update_every: 1000
