"""The ANN branch: SiamFC (Bertinetto et al. 2016) backbone, head, crops, checkpoints, quantisation and the
tracker; inference only (training lives in :mod:`htnn.training`)."""

from htnn.siamfc.backbone import AlexNetV1
from htnn.siamfc.checkpoints import CheckpointError, load_siamfc
from htnn.siamfc.head import SiamFCHead
from htnn.siamfc.network import SiamNet

__all__ = ["AlexNetV1", "SiamFCHead", "SiamNet", "CheckpointError", "load_siamfc"]
