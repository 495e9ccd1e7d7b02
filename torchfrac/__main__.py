from torchfrac.cli import main

main()
