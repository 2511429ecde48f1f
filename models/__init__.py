"""The agents shipped with uavsim, as package data (no code): each ``NAME/`` folder is one model
(``actor.pt``, its ``MODEL_CARD.md``, and for some the ``networks.pt`` that ``--init-from``
fine-tunes), ``aliases.json`` lists old names. This folder is the package ``uavsim.models``
(pyproject.toml maps it), so ``uavsim.app.zoo.catalog`` finds it through ``importlib.resources``
alike in a checkout and in an installed wheel."""
