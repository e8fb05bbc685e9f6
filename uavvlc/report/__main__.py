"""``python -m uavvlc.report <sweep folder>``."""

from uavvlc.report.markdown import main

if __name__ == "__main__":
    main()
