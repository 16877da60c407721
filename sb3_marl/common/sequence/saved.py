"""
Models of sequence actors saved before the actors became this package load as they were saved.

Those zips name their policy class by the module it lived in (``sb3_marl.common.sequence_policies``,
``sb3_marl.common.gru``), and their ``policy_kwargs`` may hold hyperparameters that every kind took then and that
the kind never read (an LSTM's ``n_heads``, the attention actor's ``ff_dim``, as the zoo's attention file set):
each kind takes its own now.
"""

import base64
import inspect
import io
import json
import pickle
import warnings
import zipfile
from typing import Any

from stable_baselines3.common.save_util import json_to_data, open_path

from sb3_marl.common.sequence import SEQUENCE_POLICIES, SequencePolicy

#: (module, name) of a class before the move -> its module now
_MOVED = {
    ("sb3_marl.common.sequence_policies", "LstmPolicy"): "sb3_marl.common.sequence.lstm",
    ("sb3_marl.common.sequence_policies", "AttentionPolicy"): "sb3_marl.common.sequence.attention",
    ("sb3_marl.common.sequence_policies", "TransformerPolicy"): "sb3_marl.common.sequence.attention",
    ("sb3_marl.common.gru", "GruPolicy"): "sb3_marl.common.sequence.gru",
}
#: the hyperparameters that every kind took before the move
_FORMERLY_SHARED = ("hidden_size", "n_heads", "ff_dim", "dropout", "n_layers")


class _MovedClasses(pickle.Unpickler):
    """An unpickler that finds the classes of :data:`_MOVED` where they are now."""

    def find_class(self, module: str, name: str) -> Any:
        return super().find_class(_MOVED.get((module, name), module), name)


def saved_policy_objects(path: Any) -> dict[str, Any]:
    """
    SB3's ``custom_objects`` that load a zip of a sequence policy saved before the move: its policy class found where
    it is now, and its ``policy_kwargs`` without the hyperparameters that its kind does not take (a warning names
    them; they never changed the network). Nothing for any other zip.

    :param path: the zip, a path or a file-like object (left at the position it was given at)
    :return: the objects, or ``{}``
    """
    file = open_path(path, "r", verbose=0, suffix="zip")
    start = file.tell()
    try:
        with zipfile.ZipFile(file) as archive:
            if "data" not in archive.namelist():
                return {}  # not a model: SB3's load says so
            data = json.loads(archive.read("data").decode())
    finally:
        if file is path:
            file.seek(start)
        else:
            file.close()
    saved_class = data.get("policy_class")
    if not isinstance(saved_class, dict) or ":serialized:" not in saved_class:
        return {}
    try:
        policy_class = _MovedClasses(io.BytesIO(base64.b64decode(saved_class[":serialized:"]))).load()
    except (pickle.UnpicklingError, ImportError, AttributeError):
        return {}  # a class that is nowhere: SB3's load says which
    if not (isinstance(policy_class, type) and issubclass(policy_class, SequencePolicy)):
        return {}
    objects: dict[str, Any] = {}
    if saved_class.get("__module__") != policy_class.__module__:
        objects["policy_class"] = policy_class
    if "policy_kwargs" in data:
        policy_kwargs = json_to_data(json.dumps({"policy_kwargs": data["policy_kwargs"]}))["policy_kwargs"]
        kind_parameters = inspect.signature(SEQUENCE_POLICIES[policy_class.kind]).parameters
        unread = sorted(key for key in policy_kwargs if key in _FORMERLY_SHARED and key not in kind_parameters)
        if unread:
            warnings.warn(
                f"The saved policy_kwargs hold {', '.join(unread)}, which {policy_class.__name__} does not take (and "
                "never read): loading without them.",
                stacklevel=3,
            )
            objects["policy_kwargs"] = {key: value for key, value in policy_kwargs.items() if key not in unread}
    return objects
