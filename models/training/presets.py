"""What the training scripts and the model card share without torch: the class order, the network
presets and the training schedule (`net.py` and `train.py` take them from here), so that
`card.py` regenerates the card on a machine without torch."""

CLASSES = ["box", "vertical_cylinder", "horizontal_cylinder", "sphere", "cutlery", "flat", "mug", "bowl"]
POINTS = 1024
MAX_OPENING = 0.08
# The segment geometry a geometry network takes, in this order (segment_geometry; docs/model.md).
GEOMETRY = ["top_m", "bottom_m", "height_m", "spread_major_m", "spread_minor_m", "log_scale"]

# Presets: "paper" is the paper's network; "cpu" is the documented reduction that trains on two
# CPU cores in this project's time budget (models/README.md).
PRESETS = {
    "paper": dict(k=20, feature_stride=1, edge=(64, 64, 128, 256), emb=1024, caps_fc=256, primary=(16, 4), digit=30, head=(512, 1024)),
    # feature_stride 4: the k-NN graphs are built on every 4th point of the canonical order (256
    # points); the heads still answer for all 1024.
    "cpu": dict(k=16, feature_stride=4, edge=(32, 32, 64, 128), emb=256, caps_fc=128, primary=(16, 4), digit=16, head=(256, 512)),
}

# Epochs of the classification and the grasping phase, and the learning rate, per preset.
SCHEDULE = {"paper": (300, 200, 1e-5), "cpu": (4, 8, 1e-3)}
