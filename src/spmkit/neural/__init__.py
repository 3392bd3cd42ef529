"""Neural forward kinematics (paper Sec. 4): IK data, cascade-forward networks, training.

Inference (:class:`NeuralFK`) needs NumPy only; training needs JAX
(``pip install 'spmkit[train]'``) and is imported lazily.
"""

from .dataset import DEFAULT_MARGIN, Dataset, Workspace, load_dataset, make_dataset
from .fk import DEFAULT_MODELS, NeuralFK, mode_chart
from .network import CascadeNetwork

__all__ = [
    "DEFAULT_MARGIN",
    "DEFAULT_MODELS",
    "CascadeNetwork",
    "Dataset",
    "NeuralFK",
    "Workspace",
    "load_dataset",
    "make_dataset",
    "mode_chart",
]
