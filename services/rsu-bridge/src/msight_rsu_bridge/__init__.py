"""MSight RSU bridge: vehicle lists on the roadside zenoh -> SAE J3224 SDSM and J2735 Proxy-BSMs
(UPER) -> RSU 4.1 Immediate Forward datagrams; plus an RSU emulator and a vehicle-side decoder."""

__version__ = "0.1.0"
