from dmt_cli.main import main

main()
