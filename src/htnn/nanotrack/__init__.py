"""NanoTrack (HonglinChu, Apache-2.0): a lightweight anchor-free Siamese tracker as an ANN branch.

Three inference engines behind one interface (:mod:`.network`: ONNX Runtime, a PyTorch port and
``cv2.dnn``), the tracking steps of OpenCV's ``cv2.TrackerNano`` (:mod:`.tracker`, constants in
:mod:`.params`), the branch on the CANN's grid that the hybrid trackers run on (:mod:`.grid`), the bundled
v2 weights (:mod:`.weights`), and the writing of a (fine-tuned) network as
the published files (:mod:`.export`; the fine-tuning is :mod:`htnn.training.nanotrack`).
"""

from htnn.nanotrack.network import (
    NanoTrackNetwork,
    OnnxNanoTrack,
    OpenCVDnnNanoTrack,
    TorchNanoTrack,
    load_network,
)
from htnn.nanotrack.params import NanoTrackParams
from htnn.nanotrack.tracker import NanoFrame, NanoTrackBranch, NanoTrackTracker
from htnn.nanotrack.weights import NanoTrackWeights, bundled_weights, weights_in

__all__ = [
    "NanoTrackNetwork",
    "OnnxNanoTrack",
    "TorchNanoTrack",
    "OpenCVDnnNanoTrack",
    "load_network",
    "NanoTrackParams",
    "NanoFrame",
    "NanoTrackBranch",
    "NanoTrackTracker",
    "NanoTrackWeights",
    "bundled_weights",
    "weights_in",
]
