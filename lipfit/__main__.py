from lipfit.cli import main

main()
