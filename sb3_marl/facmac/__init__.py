from sb3_marl.facmac.facmac import FACMAC
from sb3_marl.facmac.policies import FACMACPolicy, MixingNetwork, MlpPolicy

__all__ = ["FACMAC", "FACMACPolicy", "MixingNetwork", "MlpPolicy"]
