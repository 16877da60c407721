"""``python -m sb3_marl.train --algo maddpg --env spread-3a``: see :mod:`sb3_marl.zoo.train`."""

from sb3_marl.zoo.train import train

if __name__ == "__main__":
    train()
