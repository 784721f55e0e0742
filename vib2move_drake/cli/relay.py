"""``vib2move relay``: the vibration relay program (runs on the Raspberry Pi)."""

from __future__ import annotations

from vib2move_drake.cli import CliError
from vib2move_drake.cli.parsing import finite_float
from vib2move_drake.devices import messages
from vib2move_drake.devices.config import RelayConfig
from vib2move_drake.devices.relay import Relay, echo_stdout

HELP = ("Drive the vibration relay from the station's heartbeat (Raspberry "
        "Pi; needs the lcm and gpiozero packages).")


def add_arguments(parser):
    relay = RelayConfig()
    parser.add_argument("--lcm-url", required=True, metavar="URL",
                        help="LCM bus of the station, e.g. "
                             "udpm://239.255.76.67:7667?ttl=1")
    parser.add_argument("--status-url", metavar="URL",
                        help="where to publish the status (default: the "
                             "same bus), e.g. file://relay.lcmlog?mode=w")
    parser.add_argument("--command-channel",
                        default=messages.VIBRATION_COMMAND_CHANNEL,
                        help="default %(default)s")
    parser.add_argument("--status-channel",
                        default=messages.VIBRATION_STATUS_CHANNEL,
                        help="default %(default)s")
    parser.add_argument("--pin", type=int, default=relay.gpio_pin,
                        help="BCM GPIO number of the relay input "
                             "(default %(default)s)")
    polarity = parser.add_mutually_exclusive_group()
    polarity.add_argument("--active-high", dest="active_high",
                          action="store_true", default=relay.active_high,
                          help="pin high = relay on (default)")
    polarity.add_argument("--active-low", dest="active_high",
                          action="store_false",
                          help="pin low = relay on (low-level-trigger "
                               "boards)")
    parser.add_argument("--timeout", type=finite_float,
                        default=relay.heartbeat_timeout, metavar="S",
                        help="seconds without a fresh command before the "
                             "relay goes off (default %(default)s s)")
    parser.add_argument("--max-on", type=finite_float,
                        default=relay.max_on_time, metavar="S",
                        help="longest continuous on-time, seconds; then off "
                             "until an off command (default %(default)s s)")
    parser.add_argument("--status-period", type=finite_float,
                        default=relay.status_period, metavar="S",
                        help="seconds between status messages "
                             "(default %(default)s s)")
    parser.add_argument("--duration", type=finite_float, metavar="S",
                        help="stop after this many seconds (default: run "
                             "until SIGINT/SIGTERM)")


def run(args) -> int:
    config = RelayConfig(gpio_pin=args.pin, active_high=args.active_high,
                         heartbeat_timeout=args.timeout,
                         max_on_time=args.max_on,
                         status_period=args.status_period).validate()
    if "://" not in args.lcm_url:
        raise ValueError(f"--lcm-url {args.lcm_url!r} is not an LCM URL")
    # gpiozero is optional (the hardware extra): imported on use.
    from gpiozero.exc import BadPinFactory

    try:
        relay = Relay(config, args.lcm_url, args.command_channel,
                      args.status_channel, status_url=args.status_url,
                      echo=echo_stdout)
    except BadPinFactory:
        raise CliError(
            "gpiozero finds no GPIO here: on a Raspberry Pi install lgpio "
            "(apt install python3-lgpio); to try it elsewhere set "
            "GPIOZERO_PIN_FACTORY=mock") from None
    polarity = "active-high" if config.active_high else "active-low"
    echo_stdout(f"relay: GPIO {config.gpio_pin} ({polarity}), commands on "
                f"{args.command_channel}, timeout {config.heartbeat_timeout:g}"
                f" s, max on {config.max_on_time:g} s")
    return relay.run(duration=args.duration)
