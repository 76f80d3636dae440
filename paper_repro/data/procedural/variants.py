"""The kinds each procedural generator draws from, by aspect."""

#: The kinds each generator draws from, by aspect (documented here, checked by the tests).
VARIANTS = {
    "chair": {
        "base": ("four_legs", "swivel", "sled"),
        "back": ("solid", "vertical_slats", "horizontal_rails"),
        "arms": ("arms", "no_arms"),
    },
    "table": {
        "top": ("rectangular", "round"),
        "support": ("four_legs", "pedestal", "trestle"),
        "stretcher": ("none", "h", "box", "shelf"),
    },
    "car": {
        "body": ("sedan", "suv", "pickup", "sports"),
        "wheel": ("spokes", "disc"),
    },
}
