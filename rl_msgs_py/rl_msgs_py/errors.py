"""The contract's error and the rejection reasons it counts, with no ROS import: what the pure
modules (spaces.py, and through it the envs) raise, and what codec.py re-exports."""

MALFORMED = 'malformed'        # off the layout (whole message)
OUT_OF_RANGE = 'out_of_range'  # a value outside its range (row)


class ContractError(ValueError):
    """A message that does not follow the contract; ``reason`` is a counter name."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f'{reason}: {detail}')
        self.reason = reason
        self.detail = detail
