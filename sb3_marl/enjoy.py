"""``python -m sb3_marl.enjoy --algo maddpg --env spread-3a -f logs/``: see :mod:`sb3_marl.zoo.enjoy`."""

from sb3_marl.zoo.enjoy import enjoy

if __name__ == "__main__":
    enjoy()
