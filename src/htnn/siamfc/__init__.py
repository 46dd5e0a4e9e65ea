"""SiamFC (Bertinetto et al. 2016), the paper's ANN branch: backbone, head, crops, checkpoints, int8
quantisation and the branch the hybrid runs on (:mod:`.branch`); inference only (training lives in
:mod:`htnn.training`)."""

from htnn.siamfc.backbone import AlexNetV1
from htnn.siamfc.checkpoints import CheckpointError, load_siamfc
from htnn.siamfc.head import SiamFCHead
from htnn.siamfc.network import SiamNet

__all__ = ["AlexNetV1", "SiamFCHead", "SiamNet", "CheckpointError", "load_siamfc"]
