"""Weather augmentation: rain, snow, fog and illumination on query images (``augment``).

:mod:`~bearing_data.augment.specs` names the conditions (albumentations transforms and their
parameter ranges), :mod:`~bearing_data.augment.functional` applies one to an image
(:func:`apply_weather`, albumentations imported only then), :mod:`~bearing_data.augment.fog` is
albumentations' RandomFog, the same bytes faster, and
:mod:`~bearing_data.augment.dataset` augments a dataset (:func:`augment_dataset`).
"""

from bearing_data.augment.dataset import (
    SEED_DERIVATION,
    WEATHER_COLUMNS,
    AugmentReport,
    augment_dataset,
    augmented_path,
    dataset_weather_seed,
    variant_table,
)
from bearing_data.augment.fog import add_fog, fog_particles
from bearing_data.augment.functional import (
    apply_weather,
    build_transform,
    import_albumentations,
    mixed_condition,
)
from bearing_data.augment.specs import (
    ALBUMENTATIONS_VERSION,
    CONDITIONS,
    EVAL_CONDITIONS,
    SPECS,
    ConditionSpec,
    TransformSpec,
)

__all__ = [
    "ALBUMENTATIONS_VERSION",
    "CONDITIONS",
    "EVAL_CONDITIONS",
    "SEED_DERIVATION",
    "SPECS",
    "WEATHER_COLUMNS",
    "AugmentReport",
    "ConditionSpec",
    "TransformSpec",
    "add_fog",
    "apply_weather",
    "augment_dataset",
    "augmented_path",
    "build_transform",
    "dataset_weather_seed",
    "fog_particles",
    "import_albumentations",
    "mixed_condition",
    "variant_table",
]
